# uvms: task-priority control for underwater vehicle-manipulator systems.
# One CMake build serves three consumers: `cmake --build` (library, daemon, tests, benchmarks),
# `pip install .` through scikit-build-core (the Python package), and `cmake --install` (the daemon).
cmake_minimum_required(VERSION 3.16...3.31)
project(uvms VERSION 0.1.0 LANGUAGES C CXX)

option(UVMS_BUILD_TESTS "Build the GoogleTest suite" ON)
option(UVMS_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(UVMS_BUILD_PYTHON "Build the pybind11 extension" ON)
option(UVMS_BUILD_DAEMON "Build the uvmsd daemon" ON)
# -march=native for every target (library, tests, benchmarks, Python module alike, so that Eigen's
# alignment and vectorisation agree across them; KDL's Eigen members are only built and freed inside
# liborocos-kdl). Off by default: measured on the 2-core AVX-512 VM it gave no clear gain (mission 120 s
# ~300x either way, H13 41-51 us vs 42-44 us, H20 76-82 us vs 84-88 us, all within the machine's load
# noise), and the FMA rounding pushes test_icat's Check13.TwoRunEqualsOneRunWithBinaryActivations/1e-6
# to 2.8e-9 against its 1e-9 bound (that test amplifies rounding in the numerically null directions).
option(UVMS_NATIVE_ARCH "Compile everything with -march=native" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(orocos_kdl REQUIRED)
find_package(urdfdom REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)
# libcrypto: HMAC-SHA256 of the authenticated channels (uvms/crypto/hmac.hpp)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LCM REQUIRED IMPORTED_TARGET lcm)
# lcm-gen must match the C++ liblcm headers: pip's lcm wheel ships a newer lcm-gen (found first inside a
# venv) whose C++ output does not compile against Debian's liblcm 1.3.1. Prefer the one of the library.
pkg_get_variable(LCM_PREFIX lcm prefix)
find_program(LCM_GEN lcm-gen HINTS ${LCM_PREFIX}/bin NO_DEFAULT_PATH)
find_program(LCM_GEN lcm-gen REQUIRED)

if(UVMS_NATIVE_ARCH)
  add_compile_options(-march=native)
endif()
# Nothing in uvms reads errno after a math call; without it sqrt is one instruction instead of an
# instruction plus a guarded library call (in the solver's QR sweeps and Cholesky pivots). Results are
# unchanged: only errno would differ.
add_compile_options(-fno-math-errno)

# Warnings apply to our own targets only (see uvms_warnings), never to third-party headers.
add_library(uvms_warnings INTERFACE)
target_compile_options(uvms_warnings INTERFACE -Wall -Wextra -Wpedantic)

add_subdirectory(msgs)
add_subdirectory(cpp)
if(UVMS_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(UVMS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(UVMS_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# libuvms is one static library per component (src/<component>/*.cpp, headers in
# include/uvms/<component>/), so each part builds and tests on its own. The dependency graph below is
# the architecture: nothing may include a header of a component it does not depend on.
set(UVMS_INCLUDE_DIR ${CMAKE_CURRENT_SOURCE_DIR}/include)
include(GNUInstallDirs)

# uvms_component(NAME DEPS...) : library uvms_NAME from src/NAME/*.cpp (header-only if none).
function(uvms_component name)
  file(GLOB_RECURSE _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${name}/*.cpp)
  if(_srcs)
    add_library(uvms_${name} STATIC ${_srcs})
    target_include_directories(uvms_${name} PUBLIC $<BUILD_INTERFACE:${UVMS_INCLUDE_DIR}>
                                                   $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_link_libraries(uvms_${name} PUBLIC ${ARGN} PRIVATE uvms_warnings)
  else()
    add_library(uvms_${name} INTERFACE)
    target_include_directories(uvms_${name} INTERFACE $<BUILD_INTERFACE:${UVMS_INCLUDE_DIR}>
                                                      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_link_libraries(uvms_${name} INTERFACE ${ARGN})
  endif()
  set_property(GLOBAL APPEND PROPERTY UVMS_COMPONENTS uvms_${name})
endfunction()

# KDL ships no imported target (platform notes): wrap it in one.
add_library(uvms_kdl INTERFACE)
target_include_directories(uvms_kdl SYSTEM INTERFACE ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(uvms_kdl INTERFACE ${orocos_kdl_LIBRARIES})

uvms_component(core Eigen3::Eigen yaml-cpp)
uvms_component(icat uvms_core)
uvms_component(model uvms_core uvms_kdl urdfdom::urdfdom_model)
uvms_component(tasks uvms_icat uvms_model)
uvms_component(control uvms_tasks)
uvms_component(crypto OpenSSL::Crypto)
uvms_component(coop uvms_control uvms_msgs uvms_crypto)
uvms_component(sim uvms_coop uvms_control uvms_msgs)
uvms_component(can uvms_core Threads::Threads)
uvms_component(canopen uvms_can)
uvms_component(vehicle uvms_core)
uvms_component(daemon uvms_coop uvms_sim uvms_canopen uvms_vehicle uvms_msgs uvms_crypto Threads::Threads)

# The allocation monitor interposes malloc (see its header): an object library that executables (tests,
# benchmarks, uvmsd) link in full; deliberately not part of `uvms`, so no library carries it.
add_library(uvms_alloc_monitor OBJECT src/alloc_monitor/alloc_monitor.cpp)
target_include_directories(uvms_alloc_monitor PUBLIC ${UVMS_INCLUDE_DIR})
target_link_libraries(uvms_alloc_monitor PRIVATE uvms_warnings)

get_property(_all GLOBAL PROPERTY UVMS_COMPONENTS)
add_library(uvms INTERFACE)
target_link_libraries(uvms INTERFACE ${_all})
target_compile_definitions(uvms INTERFACE $<BUILD_INTERFACE:UVMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}">)

# The C++ SDK (`cmake --install BUILD`, component devel): headers in include/uvms and include/uvms_msgs,
# the static libraries, and lib/cmake/uvms with the exported targets uvms::uvms (everything) and
# uvms::uvms_<component>, so that a user's CMake project does find_package(uvms) (README.md).
install(TARGETS ${_all} uvms uvms_kdl uvms_msgs uvms_warnings EXPORT uvmsTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT devel)
install(DIRECTORY ${UVMS_INCLUDE_DIR}/uvms DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT devel
        PATTERN alloc_monitor EXCLUDE)
install(EXPORT uvmsTargets NAMESPACE uvms:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/uvms COMPONENT devel)
include(CMakePackageConfigHelpers)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/uvmsConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/uvmsConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/uvms)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/uvmsConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/uvmsConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/uvmsConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/uvms COMPONENT devel)

if(UVMS_BUILD_DAEMON AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/apps/CMakeLists.txt)
  add_subdirectory(apps)
endif()

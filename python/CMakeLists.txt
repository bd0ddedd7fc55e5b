# The pybind11 extension uvms._core: one binding file per component (bindings/bind_*.cpp).
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.12 CONFIG REQUIRED)
file(GLOB UVMS_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bindings/*.cpp)
pybind11_add_module(_core ${UVMS_BINDING_SOURCES})
target_link_libraries(_core PRIVATE uvms uvms_warnings)
install(TARGETS _core LIBRARY DESTINATION uvms COMPONENT python)
install(DIRECTORY ${UVMS_MSGS_PYTHON_DIR}/ DESTINATION . COMPONENT python)

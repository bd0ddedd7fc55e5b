# LCM message types: generated for C++ (header-only target uvms_msgs) and Python (package uvms_msgs).
file(GLOB UVMS_LCM_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.lcm)
set(_cpp_out ${CMAKE_CURRENT_BINARY_DIR}/cpp)
set(_py_out ${CMAKE_CURRENT_BINARY_DIR}/python)
set(_stamp ${CMAKE_CURRENT_BINARY_DIR}/lcmgen.stamp)
add_custom_command(
  OUTPUT ${_stamp}
  COMMAND ${CMAKE_COMMAND} -E remove_directory ${_cpp_out}
  COMMAND ${CMAKE_COMMAND} -E remove_directory ${_py_out}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_cpp_out}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${_py_out}
  COMMAND ${LCM_GEN} --cpp --cpp-hpath ${_cpp_out} --python --ppath ${_py_out} ${UVMS_LCM_FILES}
  COMMAND ${CMAKE_COMMAND} -E touch ${_stamp}
  DEPENDS ${UVMS_LCM_FILES}
  COMMENT "lcm-gen: C++ and Python message types")
add_custom_target(uvms_msgs_gen DEPENDS ${_stamp})
add_library(uvms_msgs INTERFACE)
add_dependencies(uvms_msgs uvms_msgs_gen)
# SYSTEM: lcm-gen output trips -Wpedantic (void* vs function pointer compare); not our code.
target_include_directories(uvms_msgs SYSTEM INTERFACE ${_cpp_out})
target_link_libraries(uvms_msgs INTERFACE PkgConfig::LCM)
set(UVMS_MSGS_PYTHON_DIR ${_py_out} PARENT_SCOPE)

# libuvms: every component under src/<component>/ is globbed into one static library, so adding a
# file to a component needs no edit here. Public headers live in include/uvms/<component>/.
file(GLOB_RECURSE UVMS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(uvms STATIC ${UVMS_SOURCES})
add_library(uvms::uvms ALIAS uvms)
target_include_directories(uvms PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${orocos_kdl_INCLUDE_DIRS})
target_link_libraries(uvms
  PUBLIC Eigen3::Eigen ${orocos_kdl_LIBRARIES} urdfdom::urdfdom_model yaml-cpp uvms_msgs Threads::Threads
  PRIVATE uvms_warnings)
target_compile_definitions(uvms PUBLIC UVMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(UVMS_BUILD_DAEMON AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/apps/CMakeLists.txt)
  add_subdirectory(apps)
endif()

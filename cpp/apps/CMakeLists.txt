# uvmsd, the vehicle daemon, and its installation (cmake --install): binary, systemd unit, example
# configurations (the daemon configuration, the mission, the vehicle description and the arm URDF).
include(GNUInstallDirs)
add_executable(uvmsd uvmsd.cpp)
target_link_libraries(uvmsd PRIVATE uvms_daemon uvms_warnings)

set(UVMS_SYSCONF_DIR ${CMAKE_INSTALL_FULL_SYSCONFDIR}/uvms)
configure_file(systemd/uvmsd.service.in ${CMAKE_CURRENT_BINARY_DIR}/uvmsd.service @ONLY)

install(TARGETS uvmsd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT daemon)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/uvmsd.service DESTINATION lib/systemd/system COMPONENT daemon)
file(GLOB _uvms_example_configs ${PROJECT_SOURCE_DIR}/config/*.yaml ${PROJECT_SOURCE_DIR}/config/*.urdf)
install(FILES ${_uvms_example_configs} DESTINATION ${CMAKE_INSTALL_DATADIR}/uvms/examples COMPONENT daemon)

# uvmsd, the vehicle daemon, and its installation (cmake --install): binary, systemd unit, example
# configurations (the daemon configuration, the mission, the vehicle description and the arm URDF).
include(GNUInstallDirs)
add_executable(uvmsd uvmsd.cpp)
target_link_libraries(uvmsd PRIVATE uvms_daemon uvms_alloc_monitor uvms_warnings)

install(TARGETS uvmsd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT daemon)
# The unit names the installed binary and configuration, so it is written at install time, for the
# prefix given then (`cmake --install --prefix P`), not the one configured.
set(_unit_in ${CMAKE_CURRENT_SOURCE_DIR}/systemd/uvmsd.service.in)
set(_unit_out ${CMAKE_CURRENT_BINARY_DIR}/uvmsd.service)
install(CODE "
  set(UVMS_BIN_DIR \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}\")
  set(UVMS_SYSCONF_DIR \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_SYSCONFDIR}/uvms\")
  configure_file(\"${_unit_in}\" \"${_unit_out}\" @ONLY)
" COMPONENT daemon)
install(FILES ${_unit_out} DESTINATION lib/systemd/system COMPONENT daemon)
# The daemon configuration references the mission, which references the vehicle file and the URDF
# (relative paths): the set is installed together, as examples and as the unit's configuration.
set(_cfg ${PROJECT_SOURCE_DIR}/config)
set(_uvms_example_configs ${_cfg}/uvmsd_single.yaml ${_cfg}/uvmsd_hil.yaml ${_cfg}/mission_single.yaml
    ${_cfg}/vehicle_single.yaml ${_cfg}/uvmsd_dual.yaml ${_cfg}/uvmsd_dual_hil.yaml ${_cfg}/mission_dual_uvmsd.yaml
    ${_cfg}/vehicle_dual.yaml ${_cfg}/arm7.urdf)
install(FILES ${_uvms_example_configs} DESTINATION ${CMAKE_INSTALL_DATADIR}/uvms/examples COMPONENT daemon)
install(FILES ${_cfg}/mission_single.yaml ${_cfg}/vehicle_single.yaml ${_cfg}/arm7.urdf
        DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/uvms COMPONENT daemon)
install(FILES ${_cfg}/uvmsd_single.yaml DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/uvms RENAME uvmsd.yaml
        COMPONENT daemon)

# Each bench/*.cpp is one Google Benchmark program (run with --benchmark_format=json); each links the
# allocation monitor, which counts only where a program arms it (bench_icat: allocs_per_cycle).
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(_src ${_benches})
  get_filename_component(_name ${_src} NAME_WE)
  add_executable(${_name} ${_src})
  target_link_libraries(${_name} PRIVATE uvms uvms_alloc_monitor benchmark::benchmark uvms_warnings)
endforeach()

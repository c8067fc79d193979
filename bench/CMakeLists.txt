# One benchmark program per hot path (Google Benchmark). Run: build/bench/<name>.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(source ${bench_sources})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${SINDY_LIBRARIES} benchmark::benchmark)
endforeach()

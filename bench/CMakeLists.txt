# One benchmark program per hot path (Google Benchmark). Run: build/bench/<name>.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(source ${bench_sources})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${SINDY_LIBRARIES} benchmark::benchmark)
endforeach()
# The Python module's overhead over the C++ fit (bench_python.py): run on demand with
# `cmake --build build --target bench_python`, never as a test.
if(TARGET sindy_python)
  add_custom_target(bench_python
    COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${SINDY_PYTHON_BUILD_DIR}
      ${SINDY_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/bench_python.py
    DEPENDS sindy_python USES_TERMINAL VERBATIM)
endif()

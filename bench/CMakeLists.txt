# One benchmark program per hot path (Google Benchmark). Run: build/bench/<name>.
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(source ${bench_sources})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${SINDY_LIBRARIES} benchmark::benchmark)
endforeach()
# The whole-process timing runs the command line it was built with.
target_compile_definitions(bench_fit_process PRIVATE SINDY_CLI_PATH="$<TARGET_FILE:sindy>")
add_dependencies(bench_fit_process sindy)
# The Python module's overhead over the C++ fit (bench_python.py): run on demand with
# `cmake --build build --target bench_python`, never as a test.
if(TARGET sindy_python)
  add_custom_target(bench_python
    COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${SINDY_PYTHON_BUILD_DIR}
      ${SINDY_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/bench_python.py
    DEPENDS sindy_python USES_TERMINAL VERBATIM)
endif()
# SAC updates against PyTorch's, side by side (bench_sac_side_by_side.py; needs python3-torch):
# run on demand with `cmake --build build --target bench_sac_side_by_side`. The interpreter is the
# module's (Debian's python3 has Debian's PyTorch) or /usr/bin/python3.
if(SINDY_PYTHON_EXECUTABLE)
  set(sac_python ${SINDY_PYTHON_EXECUTABLE})
else()
  set(sac_python /usr/bin/python3)
endif()
add_custom_target(bench_sac_side_by_side
  COMMAND ${sac_python} ${CMAKE_CURRENT_SOURCE_DIR}/bench_sac_side_by_side.py
    --bench-rl $<TARGET_FILE:bench_rl>
  DEPENDS bench_rl USES_TERMINAL VERBATIM)

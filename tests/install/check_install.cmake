# CTest `install.examples`: installs this build into a fresh temporary prefix, configures
# examples/ as a separate project with find_package(sindy) against that prefix only, builds it,
# and runs each example and the installed tool, so that a broken install (a missing header, an
# unexported target, a dependency the package config does not find, a model file not installed)
# fails the suite.
#   cmake -DBUILD_DIR=... -DSOURCE_DIR=... -DWORK_DIR=... -P check_install.cmake
foreach(var BUILD_DIR SOURCE_DIR WORK_DIR)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "check_install.cmake: -D${var}=... is required")
  endif()
endforeach()
set(prefix "${WORK_DIR}/prefix")
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

function(run what)
  execute_process(COMMAND ${ARGN} WORKING_DIRECTORY "${WORK_DIR}" RESULT_VARIABLE rc
                  OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
  message(STATUS "${what}: ok")
endfunction()

function(expect text pattern what)
  if(NOT text MATCHES "${pattern}")
    message(FATAL_ERROR "${what}: expected output matching '${pattern}', got:\n${text}")
  endif()
endfunction()

run("cmake --install" ${CMAKE_COMMAND} --install "${BUILD_DIR}" --prefix "${prefix}")
foreach(file bin/sindy include/sysid/sysid.hpp include/rl/rl.hpp lib/cmake/sindy/sindyConfig.cmake
        lib/cmake/sindy/sindyConfigVersion.cmake share/sindy/models/inverted_pendulum.xml)
  if(NOT EXISTS "${prefix}/${file}")
    message(FATAL_ERROR "cmake --install did not install ${file}")
  endif()
endforeach()

# The examples see the prefix only (no build tree on their include or package path).
run("configure examples" ${CMAKE_COMMAND} -S "${SOURCE_DIR}/examples" -B "${WORK_DIR}/examples"
    -G Ninja -DCMAKE_BUILD_TYPE=Release "-DCMAKE_PREFIX_PATH=${prefix}"
    -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF)
run("build examples" ${CMAKE_COMMAND} --build "${WORK_DIR}/examples" -j2)

# The installed tool makes the data; the first example fits and simulates it.
run("installed sindy simulate" "${prefix}/bin/sindy" simulate
    "${SOURCE_DIR}/docs/examples/lorenz_true.json" --x0 -8,8,27 --t-end 5 --dt 0.002
    --rtol 1e-12 --atol 1e-12 -o "${WORK_DIR}/lorenz.csv")
run("fit_csv_and_simulate" "${WORK_DIR}/examples/fit_csv_and_simulate" "${WORK_DIR}/lorenz.csv" x,y,z)
expect("${last_output}" "x' = -10 x \\+ 10 y" "fit_csv_and_simulate")
expect("${last_output}" "free run over 2501 samples" "fit_csv_and_simulate")
run("record_fit_validate" "${WORK_DIR}/examples/record_fit_validate")
expect("${last_output}" "7 found, 0 spurious, 0 missed; gate passed" "record_fit_validate")
run("train_on_learned_model" "${WORK_DIR}/examples/train_on_learned_model" 1500)
expect("${last_output}" "20 real steps, 1500 model steps" "train_on_learned_model")
# The installed tool finds MuJoCo's model in <prefix>/share/sindy/models.
run("installed sindy record InvertedPendulum-v4" "${prefix}/bin/sindy" record
    --env InvertedPendulum-v4 --steps 5 --episodes 1 --seed 0 -o "${WORK_DIR}/ip.csv")
file(REMOVE_RECURSE "${WORK_DIR}")

# envs depends on nothing of ours. MuJoCo stays PRIVATE: no mjModel in our headers.
file(GLOB envs_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(envs ${envs_sources})
target_include_directories(envs PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
sindy_library(envs)
target_link_libraries(envs PUBLIC Eigen3::Eigen PRIVATE mujoco::mujoco)
# Gymnasium's arithmetic is plain IEEE double with no fused multiply-add; keep it so even when
# the build targets a CPU with FMA, so that trajectories match to the last bit.
target_compile_options(envs PRIVATE -ffp-contract=off)
# The MJCF models: found at run time next to the library's consumers (see envs/src), with the
# source tree as the fallback, so no binary depends on the working directory.
target_compile_definitions(envs PRIVATE SINDY_ENVS_MODEL_DIR="${SINDY_SOURCE_ASSETS}"
  SINDY_ENVS_INSTALLED_MODEL_DIR="${CMAKE_INSTALL_PREFIX}/${SINDY_INSTALL_MODEL_DIR}"
  SINDY_ENVS_RELATIVE_MODEL_DIR="${SINDY_INSTALL_MODEL_DIR}")
install(FILES ${SINDY_SOURCE_ASSETS}/inverted_pendulum.xml DESTINATION ${SINDY_INSTALL_MODEL_DIR})

# Copy the models to <build>/envs/models, where build/sindy (<exe dir>/envs/models) and the
# programs in build/tests and build/bench (<exe dir>/../envs/models) look first.
file(GLOB envs_models CONFIGURE_DEPENDS ${SINDY_SOURCE_ASSETS}/*.xml)
set(envs_model_copies "")
foreach(model ${envs_models})
  get_filename_component(name ${model} NAME)
  set(copy ${CMAKE_CURRENT_BINARY_DIR}/models/${name})
  add_custom_command(OUTPUT ${copy}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${model} ${copy}
    DEPENDS ${model}
    COMMENT "Copying envs model ${name}")
  list(APPEND envs_model_copies ${copy})
endforeach()
add_custom_target(envs_models ALL DEPENDS ${envs_model_copies})
add_dependencies(envs envs_models)

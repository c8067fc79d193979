# envs depends on nothing of ours. MuJoCo stays PRIVATE: no mjModel in our headers.
file(GLOB envs_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(envs ${envs_sources})
target_include_directories(envs PUBLIC include PRIVATE src)
target_link_libraries(envs PUBLIC Eigen3::Eigen PRIVATE mujoco::mujoco)
# The MJCF models: found at run time next to the library's consumers (see envs/src), with the
# source tree as the fallback, so no binary depends on the working directory.
target_compile_definitions(envs PRIVATE SINDY_ENVS_MODEL_DIR="${SINDY_SOURCE_ASSETS}")

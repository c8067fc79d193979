# Programs to start from, built against an installed sindy:
#   cmake --install build --prefix ~/.local
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=~/.local && cmake --build build-examples
# (The test suite does exactly this with a temporary prefix: tests/install/check_install.cmake.)
cmake_minimum_required(VERSION 3.22)
project(sindy_examples LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(sindy 0.1 REQUIRED)

# 1. Fit a continuous model from a CSV file and simulate it with CVODE.
add_executable(fit_csv_and_simulate fit_csv_and_simulate.cpp)
target_link_libraries(fit_csv_and_simulate PRIVATE sindy::sysid sindy::integrators)
# 2. Record an environment, fit its discrete map and check it against the true dynamics.
add_executable(record_fit_validate record_fit_validate.cpp)
target_link_libraries(record_fit_validate PRIVATE sindy::envs sindy::sysid sindy::validation)
# 3. Train a policy on a learned model (Dyna-SINDy) and evaluate it on the real env.
add_executable(train_on_learned_model train_on_learned_model.cpp)
target_link_libraries(train_on_learned_model PRIVATE sindy::rl)

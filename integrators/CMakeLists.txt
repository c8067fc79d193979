# SUNDIALS stays PRIVATE: no N_Vector leaks into our headers.
add_library(integrators src/ode.cpp src/cvode.cpp src/arkode.cpp src/adaptive.cpp src/rk4.cpp
  src/sundials_callbacks.cpp src/switching.cpp)
target_include_directories(integrators PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
sindy_library(integrators)
target_link_libraries(integrators PUBLIC Eigen3::Eigen
  PRIVATE SUNDIALS::cvode_shared SUNDIALS::arkode_shared SUNDIALS::nvecserial_shared
          SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsoldense_shared)

# SUNDIALS stays PRIVATE: no N_Vector leaks into our headers.
add_library(integrators src/ode.cpp src/cvode.cpp src/rk4.cpp)
target_include_directories(integrators PUBLIC include PRIVATE src)
target_link_libraries(integrators PUBLIC Eigen3::Eigen
  PRIVATE SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared SUNDIALS::sunmatrixdense_shared
          SUNDIALS::sunlinsoldense_shared)

file(GLOB sysid_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(sysid ${sysid_sources})
target_include_directories(sysid PUBLIC include PRIVATE src)
target_link_libraries(sysid PUBLIC integrators Eigen3::Eigen PRIVATE nlohmann_json::nlohmann_json Ceres::ceres)

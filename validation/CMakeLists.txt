file(GLOB validation_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT validation_sources)
  return()  # no sources yet
endif()
add_library(validation ${validation_sources})
target_include_directories(validation PUBLIC include PRIVATE src)
target_link_libraries(validation PUBLIC sysid envs integrators Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json)

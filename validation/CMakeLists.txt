file(GLOB validation_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT validation_sources)
  return()  # no sources yet
endif()
add_library(validation ${validation_sources})
target_include_directories(validation PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
sindy_library(validation)
target_link_libraries(validation PUBLIC sysid envs integrators Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json Threads::Threads)

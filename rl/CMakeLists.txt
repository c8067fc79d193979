file(GLOB rl_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(NOT rl_sources)
  return()  # no sources yet
endif()
add_library(rl ${rl_sources})
target_include_directories(rl PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
sindy_library(rl)
target_link_libraries(rl PUBLIC envs sysid integrators Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB)

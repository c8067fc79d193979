file(GLOB sysid_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(SINDY_FUZZ)
  # The fuzz targets read CSV, expressions and model files; the Ceres refinement (the largest
  # translation unit by far, ~4 min under clang + ASan) is not fuzzed and not needed to link them.
  list(FILTER sysid_sources EXCLUDE REGEX "/refine\\.cpp$")
endif()
add_library(sysid ${sysid_sources})
target_include_directories(sysid PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}> PRIVATE src)
sindy_library(sysid)
# Threads: ParseCsv reads long texts in two halves at once.
target_link_libraries(sysid PUBLIC integrators Eigen3::Eigen PRIVATE nlohmann_json::nlohmann_json
  Threads::Threads)
if(NOT SINDY_FUZZ)
  target_link_libraries(sysid PRIVATE Ceres::ceres)
endif()

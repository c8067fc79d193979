# Installation of the libraries, their headers, the `sindy` tool and a CMake package, so that
#   find_package(sindy 0.1 REQUIRED)
#   target_link_libraries(my_program PRIVATE sindy::sysid sindy::rl)
# works from any prefix given to `cmake --install build --prefix P`.
include(CMakePackageConfigHelpers)

set(SINDY_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/sindy")

# sindy_library(NAME): the alias sindy::NAME (the same spelling inside this build and for a
# project that finds the installed package), and the install rules of the library and of its
# public headers (NAME/include/NAME/*.hpp, umbrella header NAME/NAME.hpp included).
function(sindy_library name)
  add_library(sindy::${name} ALIAS ${name})
  set_target_properties(${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME sindy_${name})
  # Consumers must compile Eigen for the same CPU as the library (see SINDY_NATIVE).
  if(SINDY_NATIVE)
    target_compile_options(${name} INTERFACE -march=native)
  endif()
  install(TARGETS ${name} EXPORT sindyTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/${name}
    DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp")
endfunction()

# The export set, the package config (which finds the dependencies the static libraries link)
# and its version file.
function(sindy_install_package)
  install(EXPORT sindyTargets NAMESPACE sindy:: DESTINATION ${SINDY_INSTALL_CMAKEDIR}
    FILE sindyTargets.cmake)
  configure_package_config_file(${CMAKE_SOURCE_DIR}/cmake/sindyConfig.cmake.in
    ${CMAKE_BINARY_DIR}/sindyConfig.cmake INSTALL_DESTINATION ${SINDY_INSTALL_CMAKEDIR})
  write_basic_package_version_file(${CMAKE_BINARY_DIR}/sindyConfigVersion.cmake
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_BINARY_DIR}/sindyConfig.cmake ${CMAKE_BINARY_DIR}/sindyConfigVersion.cmake
    DESTINATION ${SINDY_INSTALL_CMAKEDIR})
endfunction()

# sindy_install_python_module(TARGET PACKAGE_SOURCE_DIR DESTINATION): the Python package `sindy`
# in DESTINATION/sindy (relative to the prefix): the compiled extension TARGET (sindy._core), the
# package's .py files, and the MJCF models, which the package points SINDY_MODEL_DIR at when it is
# imported from there (the installed extension may live far from <prefix>/share). Component
# "python": `cmake --install build --component python --prefix P` installs the package alone.
function(sindy_install_python_module target package_source destination)
  install(TARGETS ${target} LIBRARY DESTINATION ${destination}/sindy COMPONENT python)
  install(DIRECTORY ${package_source}/ DESTINATION ${destination}/sindy COMPONENT python
    FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)
  file(GLOB models ${SINDY_SOURCE_ASSETS}/*.xml)
  install(FILES ${models} DESTINATION ${destination}/sindy/models COMPONENT python)
endfunction()

# The Python module `sindy`: the compiled extension sindy._core (pybind11, src/) and the
# pure-Python package around it (sindy/). The build assembles the package in
# <build>/python/sindy/, so that
#   PYTHONPATH=<build>/python python3 -c "import sindy"
# works without installing; `cmake --install` puts it in SINDY_PYTHON_INSTALL_DIR (below).

# The interpreter: the first `python3` that can import numpy (the module's arrays are numpy
# arrays), trying the one on PATH before the system's. A PATH that starts with a Python of its own
# (pyenv, a virtualenv without numpy) would otherwise give a module that cannot be imported by the
# interpreter the tests run. -DPython3_EXECUTABLE=... chooses one explicitly.
if(NOT Python3_EXECUTABLE)
  find_program(sindy_path_python3 NAMES python3 NO_CACHE)
  foreach(candidate ${sindy_path_python3} /usr/bin/python3)
    execute_process(COMMAND ${candidate} -c "import numpy" RESULT_VARIABLE has_numpy
      OUTPUT_QUIET ERROR_QUIET)
    if(has_numpy EQUAL 0)
      set(Python3_EXECUTABLE ${candidate} CACHE FILEPATH "The interpreter of the module sindy")
      break()
    endif()
  endforeach()
  if(NOT Python3_EXECUTABLE)
    message(FATAL_ERROR "python/: no python3 with numpy found (scripts/setup installs "
      "python3-numpy); configure with -DSINDY_BUILD_PYTHON=OFF to build without the module")
  endif()
endif()
find_package(Python3 3.8 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)
message(STATUS
  "Python module sindy: ${Python3_EXECUTABLE} (${Python3_VERSION}), pybind11 ${pybind11_VERSION}")
# For the targets that run Python elsewhere in the tree (bench/).
set(SINDY_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} PARENT_SCOPE)
set(SINDY_PYTHON_BUILD_DIR ${CMAKE_CURRENT_BINARY_DIR} PARENT_SCOPE)

set(package_dir ${CMAKE_CURRENT_BINARY_DIR}/sindy)

# sindy._core. NO_EXTRAS: no link-time optimisation and no stripping (the static libraries are
# not built for LTO, and on two cores the LTO link would dominate the build).
file(GLOB core_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(sindy_python MODULE NO_EXTRAS ${core_sources})
set_target_properties(sindy_python PROPERTIES OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${package_dir})
target_include_directories(sindy_python PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(sindy_python PRIVATE ${SINDY_LIBRARIES} nlohmann_json::nlohmann_json)
target_compile_definitions(sindy_python PRIVATE SINDY_VERSION="${PROJECT_VERSION}")
# The static libraries' symbols stay inside the extension: only PyInit__core is exported, so two
# extensions that link different builds of Eigen, Ceres or our libraries cannot collide.
target_link_options(sindy_python PRIVATE -Wl,--exclude-libs,ALL)

# The pure-Python files, copied at build time so that an edit reaches the build tree.
file(GLOB package_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sindy/*.py)
set(package_copies)
foreach(source ${package_sources})
  get_filename_component(name ${source} NAME)
  add_custom_command(OUTPUT ${package_dir}/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${source} ${package_dir}/${name}
    DEPENDS ${source} COMMENT "Copying python/sindy/${name}" VERBATIM)
  list(APPEND package_copies ${package_dir}/${name})
endforeach()
add_custom_target(sindy_python_package ALL DEPENDS ${package_copies})
add_dependencies(sindy_python sindy_python_package)

# Where `cmake --install` puts the package: the interpreter's platform site directory made
# relative to its prefix (Debian: lib/python3/dist-packages), under CMAKE_INSTALL_PREFIX.
execute_process(COMMAND ${Python3_EXECUTABLE} -c "import sys; print(sys.prefix)"
  OUTPUT_VARIABLE python_prefix OUTPUT_STRIP_TRAILING_WHITESPACE)
file(RELATIVE_PATH default_install_dir ${python_prefix} ${Python3_SITEARCH})
if(default_install_dir MATCHES "^\\.\\.")  # a site directory outside the prefix
  set(default_install_dir ${CMAKE_INSTALL_LIBDIR}/python3/dist-packages)
endif()
set(SINDY_PYTHON_INSTALL_DIR ${default_install_dir} CACHE STRING
  "Where the package sindy is installed, relative to CMAKE_INSTALL_PREFIX")
sindy_install_python_module(sindy_python ${CMAKE_CURRENT_SOURCE_DIR}/sindy
  ${SINDY_PYTHON_INSTALL_DIR})

# The tests: tests/python/test_*.py, one CTest entry per file, run by pytest against the package in
# the build tree. Not in sanitizer builds: an extension built with ASan cannot be loaded by an
# uninstrumented interpreter.
if(SINDY_BUILD_TESTS AND NOT SINDY_SANITIZE)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest" RESULT_VARIABLE has_pytest
    OUTPUT_QUIET ERROR_QUIET)
  if(NOT has_pytest EQUAL 0)
    message(WARNING "python/: ${Python3_EXECUTABLE} has no pytest (python3-pytest): the Python "
                    "tests are not registered")
  else()
    enable_testing()
    # The package in the build tree, the tool of the same build, and where the sources and the
    # build are (the tests run the tool, read README.md and install the package).
    set(test_environment PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR} PYTHONDONTWRITEBYTECODE=1
      SINDY_CLI=$<TARGET_FILE:sindy> SINDY_SOURCE_DIR=${CMAKE_SOURCE_DIR}
      SINDY_BUILD_DIR=${CMAKE_BINARY_DIR} SINDY_PYTHON_INSTALL_DIR=${SINDY_PYTHON_INSTALL_DIR}
      SINDY_CMAKE=${CMAKE_COMMAND})
    file(GLOB python_tests CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/python/test_*.py)
    foreach(test_file ${python_tests})
      get_filename_component(name ${test_file} NAME_WE)
      string(REGEX REPLACE "^test_" "" name ${name})
      # -p no:cacheprovider and no bytecode: the run writes nothing into the source tree.
      add_test(NAME python.${name}
        COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test_file}
        WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
      set_tests_properties(python.${name} PROPERTIES TIMEOUT 600
        ENVIRONMENT "${test_environment}")
    endforeach()
  endif()
endif()

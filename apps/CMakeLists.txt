file(GLOB command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp)
add_executable(sindy main.cpp cli_common.cpp ${command_sources})
target_include_directories(sindy PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sindy PRIVATE ${SINDY_LIBRARIES} CLI11::CLI11 nlohmann_json::nlohmann_json)
# The tool lives at build/sindy.
set_target_properties(sindy PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
install(TARGETS sindy RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

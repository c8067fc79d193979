# libFuzzer targets (clang only): configured with -DSINDY_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++,
# which builds the libraries they need with coverage instrumentation and the sanitizers. Run them
# with scripts/fuzz.
foreach(target csv expression model)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE sysid)
  target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()

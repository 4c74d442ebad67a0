# libFuzzer targets (HOPLAN_FUZZ, the `fuzz` preset): one per reader of outside input.
# scripts/fuzz.sh runs them on their seed corpora (tests/fuzz/corpus/<target>/).
foreach(target npy safetensors problem_json log_db map_gpkg cli)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE hoplan_cli)
  target_include_directories(fuzz_${target} PRIVATE ${CMAKE_SOURCE_DIR})
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
  hoplan_set_warnings(fuzz_${target})
endforeach()

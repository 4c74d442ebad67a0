# HOPLAN_SANITIZE=ON builds everything with ASan + UBSan (the `asan` preset).
if(HOPLAN_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

# HOPLAN_FUZZ=ON (the `fuzz` preset, clang only) also instruments everything for libFuzzer's
# coverage and builds the targets under tests/fuzz/ (each links -fsanitize=fuzzer).
if(HOPLAN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "HOPLAN_FUZZ needs clang (libFuzzer): configure with the `fuzz` preset (clang++-14)")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

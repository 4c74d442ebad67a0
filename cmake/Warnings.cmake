# Warnings every hoplan target compiles with (-Wall -Wextra clean is the bar).
function(hoplan_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
    -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual -Wconversion -Wno-sign-conversion)
  # GCC 12 reports -Wrestrict false positives inside libstdc++'s string operator+ at -O3
  # (GCC bug 105329); the warning is kept on other compilers.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  # GCC notes that passing 64-byte vectors by value changed ABI in GCC 4.6; the kernels'
  # vector helpers are internal and inlined, and the source pragmas do not reach every
  # target_clones copy.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-psabi)
  endif()
  # GCC's -Wmaybe-uninitialized gives false positives inside libstdc++ (std::regex,
  # std::function) under -fsanitize; sanitizer builds find real uninitialised reads anyway.
  if(HOPLAN_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
  if(HOPLAN_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

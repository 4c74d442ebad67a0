# Run by ctest: proves that a GLSL error fails the build, reported as file:line.
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})

function(expect_failure shader root expect_text)
  get_filename_component(name ${shader} NAME_WE)
  execute_process(COMMAND ${TOOL} embed --root ${root} --in ${shader} --name ${name} --out ${WORK}/${name}.cpp
                          --glslang ${GLSLANG}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(rc EQUAL 0)
    message(FATAL_ERROR "${shader}: the shader tool accepted a broken shader")
  endif()
  string(FIND "${err}" "${expect_text}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "${shader}: expected '${expect_text}' in the diagnostics, got:\n${err}")
  endif()
  if(EXISTS ${WORK}/${name}.cpp)
    message(FATAL_ERROR "${shader}: a failed validation left ${name}.cpp behind")
  endif()
endfunction()

# 1. Every real shader, with a syntax error appended at a known line.
file(GLOB shaders ${SHADERS}/*.comp)
list(LENGTH shaders count)
if(count EQUAL 0)
  message(FATAL_ERROR "no shaders found under ${SHADERS}")
endif()
file(COPY ${SHADERS}/common DESTINATION ${WORK}/tree)
foreach(shader ${shaders})
  get_filename_component(fname ${shader} NAME)
  file(READ ${shader} text)
  string(REGEX MATCHALL "\n" newlines "${text}")
  list(LENGTH newlines lines)
  math(EXPR bad_line "${lines} + 1")
  file(WRITE ${WORK}/tree/${fname} "${text}int broken = ;\n")
  expect_failure(${WORK}/tree/${fname} ${WORK}/tree "tree/${fname}:${bad_line}: error")
  # The untouched shader passes.
  get_filename_component(name ${shader} NAME_WE)
  execute_process(COMMAND ${TOOL} embed --root ${SHADERS} --in ${shader} --name ${name} --out ${WORK}/${name}.ok.cpp
                          --glslang ${GLSLANG} RESULT_VARIABLE rc ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${shader}: the unmodified shader failed validation:\n${err}")
  endif()
endforeach()

# 2. An error inside an included file is reported against that file.
expect_failure(${FIXTURES}/uses_bad_include.comp ${FIXTURES} "shader_validation/common/bad.glsl:3: error")
# 3. A missing include names the including file and line.
expect_failure(${FIXTURES}/missing_include.comp ${FIXTURES} "missing_include.comp:2: error: included file")
message(STATUS "validated ${count} shaders and the error fixtures")

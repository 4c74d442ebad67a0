#pragma once
// A compute shader embedded at build time (cmake/Shaders.cmake): includes already
// inlined, validated by glslangValidator, with a map from each line of `source` back to
// the original file and line so driver errors point at shaders/<file>:<line>.
#include <cstdint>
#include <span>
#include <string_view>

namespace hoplan::gl {

struct EmbeddedShader {
  const char* name;            // file stem: "raster" for shaders/raster.comp
  const char* source;          // full GLSL source, starting with its #version line
  const char* const* files;    // original files that make up `source`
  const std::uint16_t* line_file;  // per source line (0-based): index into files
  const std::uint32_t* line_number;  // per source line: 1-based line in that file
  std::uint32_t line_count;
};

// Every shader under shaders/*.comp (generated registry).
std::span<const EmbeddedShader* const> embedded_shaders();

// The shader named `name`; throws std::runtime_error listing the known names if absent.
const EmbeddedShader& find_shader(std::string_view name);

}  // namespace hoplan::gl

#pragma once
// Compute programs built from embedded shaders, compiled once per context and cached
// by (shader, defines, local size).
#include <array>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "host/gl/gl_api.h"

namespace hoplan::gl {

struct EmbeddedShader;

using Defines = std::vector<std::pair<std::string, std::string>>;

struct Program {
  GLuint id = 0;
  std::array<int, 3> local_size{1, 1, 1};
  std::string label;  // "raster[LOCAL_X=16,...]" for messages
  GLint uniform(const char* name) const;  // -1 if the compiler removed it
};

class ProgramCache {
 public:
  ProgramCache() = default;
  ~ProgramCache();
  ProgramCache(const ProgramCache&) = delete;
  ProgramCache& operator=(const ProgramCache&) = delete;

  // The program for `shader` with LOCAL_X/Y/Z = local_size and `defines` prepended.
  // Compile or link errors throw std::runtime_error with shaders/<file>:<line>.
  const Program& get(const std::string& shader, std::array<int, 3> local_size, const Defines& defines = {});
  void clear();  // deletes every program (the context must be current)
  std::size_t size() const { return programs_.size(); }
  int compilations() const { return compilations_; }

  // The exact source handed to the driver (exposed for tests and error reports).
  static std::string compose_source(const EmbeddedShader& shader, std::array<int, 3> local_size,
                                    const Defines& defines);

 private:
  std::map<std::string, Program> programs_;  // key: composed source (unique per variant)
  int compilations_ = 0;
};

// Maps a driver log ("0:12(5): error" from Mesa, "0(12) : error" from NVIDIA) onto the
// shader's original files and lines. `header_lines` lines were prepended before line 2.
std::string map_driver_log(const EmbeddedShader& shader, const std::string& log);

}  // namespace hoplan::gl

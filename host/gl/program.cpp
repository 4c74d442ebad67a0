#include "host/gl/program.h"

#include <regex>
#include <sstream>
#include <stdexcept>

#include "host/gl/embedded_shader.h"

namespace hoplan::gl {

const EmbeddedShader& find_shader(std::string_view name) {
  std::string known;
  for (const EmbeddedShader* s : embedded_shaders()) {
    if (name == s->name) return *s;
    known += std::string(known.empty() ? "" : ", ") + s->name;
  }
  throw std::runtime_error("no embedded shader '" + std::string(name) + "' (known: " + known + ")");
}

GLint Program::uniform(const char* name) const { return api().GetUniformLocation(id, name); }

ProgramCache::~ProgramCache() { clear(); }

void ProgramCache::clear() {
  // Only while a context is current; a destroyed context took its programs with it.
  if (api().DeleteProgram) {
    for (auto& [key, p] : programs_) api().DeleteProgram(p.id);
  }
  programs_.clear();
}

std::string ProgramCache::compose_source(const EmbeddedShader& shader, std::array<int, 3> local_size,
                                         const Defines& defines) {
  const std::string src = shader.source;
  const std::size_t eol = src.find('\n');
  std::string out = src.substr(0, eol + 1);  // the #version line stays first
  out += "#define LOCAL_X " + std::to_string(local_size[0]) + "\n";
  out += "#define LOCAL_Y " + std::to_string(local_size[1]) + "\n";
  out += "#define LOCAL_Z " + std::to_string(local_size[2]) + "\n";
  for (const auto& [k, v] : defines) out += "#define " + k + " " + v + "\n";
  out += "#line 2\n";  // driver line numbers stay those of the embedded source
  out += src.substr(eol + 1);
  return out;
}

std::string map_driver_log(const EmbeddedShader& shader, const std::string& log) {
  static const std::regex mesa_re(R"(^\d+:(\d+)\(\d+\): (.*)$)");
  static const std::regex nv_re(R"(^\d+\((\d+)\) : (.*)$)");
  std::istringstream in(log);
  std::ostringstream out;
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_match(line, m, mesa_re) || std::regex_match(line, m, nv_re)) {
      const unsigned long n = std::stoul(m[1].str());
      if (n >= 1 && n <= shader.line_count) {
        out << "shaders/" << shader.files[shader.line_file[n - 1]] << ":" << shader.line_number[n - 1] << ": "
            << m[2].str() << "\n";
        continue;
      }
    }
    out << line << "\n";
  }
  return out.str();
}

namespace {

std::string shader_log(GLuint shader) {
  GLint len = 0;
  api().GetShaderiv(shader, GL_INFO_LOG_LENGTH, &len);
  std::string log(static_cast<std::size_t>(std::max(len, 1)), '\0');
  api().GetShaderInfoLog(shader, len, nullptr, log.data());
  return log.c_str();
}

std::string program_log(GLuint program) {
  GLint len = 0;
  api().GetProgramiv(program, GL_INFO_LOG_LENGTH, &len);
  std::string log(static_cast<std::size_t>(std::max(len, 1)), '\0');
  api().GetProgramInfoLog(program, len, nullptr, log.data());
  return log.c_str();
}

}  // namespace

const Program& ProgramCache::get(const std::string& name, std::array<int, 3> local_size, const Defines& defines) {
  const EmbeddedShader& shader = find_shader(name);
  std::string source = compose_source(shader, local_size, defines);
  if (auto it = programs_.find(source); it != programs_.end()) return it->second;

  std::string label = name + "[" + std::to_string(local_size[0]) + "x" + std::to_string(local_size[1]) + "x" +
                      std::to_string(local_size[2]);
  for (const auto& [k, v] : defines) label += "," + k + "=" + v;
  label += "]";

  Api& gl = api();
  const GLuint sh = gl.CreateShader(GL_COMPUTE_SHADER);
  const char* text = source.c_str();
  gl.ShaderSource(sh, 1, &text, nullptr);
  gl.CompileShader(sh);
  GLint ok = 0;
  gl.GetShaderiv(sh, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    const std::string log = shader_log(sh);
    gl.DeleteShader(sh);
    throw std::runtime_error("compiling " + label + " failed:\n" + map_driver_log(shader, log));
  }
  const GLuint prog = gl.CreateProgram();
  gl.AttachShader(prog, sh);
  gl.LinkProgram(prog);
  gl.DeleteShader(sh);
  gl.GetProgramiv(prog, GL_LINK_STATUS, &ok);
  if (!ok) {
    const std::string log = program_log(prog);
    gl.DeleteProgram(prog);
    throw std::runtime_error("linking " + label + " failed:\n" + map_driver_log(shader, log));
  }
  ++compilations_;
  Program p{prog, local_size, label};
  return programs_.emplace(std::move(source), std::move(p)).first->second;
}

}  // namespace hoplan::gl

// hoplan_shader_tool: build-time preprocessing, validation and embedding of shaders.
//
//   hoplan_shader_tool embed --root DIR --in FILE.comp --name NAME --out OUT.cpp
//                            --glslang PATH
//
// Inlines `#include "rel/path.glsl"` (relative to --root, each file once), runs
// glslangValidator on the result, prints its diagnostics against the original
// file:line, and on success writes a C++ file defining `hoplan_shader_NAME`.
// Exit status 1 on any error, so a GLSL error fails the build.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

struct Line {
  std::string text;
  int file;     // index into files
  int number;   // 1-based
};

struct Resolved {
  std::vector<std::string> files;  // display names, relative to the root's parent
  std::vector<Line> lines;
};

std::string display_name(const fs::path& p, const fs::path& root) {
  return (root.filename() / fs::relative(p, root)).generic_string();
}

bool resolve(const fs::path& file, const fs::path& root, Resolved& out, std::set<fs::path>& seen,
             std::vector<fs::path>& stack, std::string& error) {
  const fs::path canonical = fs::weakly_canonical(file);
  for (const auto& s : stack) {
    if (s == canonical) {
      error = display_name(file, root) + ": include cycle";
      return false;
    }
  }
  if (seen.count(canonical)) return true;  // each include once, like #pragma once
  seen.insert(canonical);
  std::ifstream in(file);
  if (!in) {
    error = file.string() + ": cannot open";
    return false;
  }
  const int index = static_cast<int>(out.files.size());
  out.files.push_back(display_name(canonical, root));
  stack.push_back(canonical);
  static const std::regex include_re(R"(^\s*#\s*include\s+\"([^\"]+)\"\s*$)");
  std::string text;
  int number = 0;
  while (std::getline(in, text)) {
    ++number;
    std::smatch m;
    if (std::regex_match(text, m, include_re)) {
      const fs::path inc = root / m[1].str();
      if (!fs::exists(inc)) {
        error = out.files[index] + ":" + std::to_string(number) + ": error: included file '" +
                m[1].str() + "' not found under " + root.string();
        return false;
      }
      if (!resolve(inc, root, out, seen, stack, error)) return false;
      continue;
    }
    out.lines.push_back({text, index, number});
  }
  stack.pop_back();
  return true;
}

std::string run_capture(const std::string& cmd, int& status) {
  std::string output;
  FILE* pipe = popen((cmd + " 2>&1").c_str(), "r");
  if (!pipe) {
    status = -1;
    return "popen failed";
  }
  char buf[4096];
  while (size_t n = fread(buf, 1, sizeof buf, pipe)) output.append(buf, n);
  status = pclose(pipe);
  return output;
}

// glslang prints "ERROR: <file>:<line>: msg" (or "0:<line>"): map the line back.
std::string map_diagnostics(const std::string& log, const Resolved& r) {
  static const std::regex diag_re(R"(^(ERROR|WARNING): [^:]*:(\d+): (.*)$)");
  std::istringstream in(log);
  std::ostringstream out;
  std::string line;
  while (std::getline(in, line)) {
    std::smatch m;
    if (std::regex_match(line, m, diag_re)) {
      const size_t n = std::stoul(m[2].str());
      const std::string kind = m[1].str() == "ERROR" ? "error" : "warning";
      if (n >= 1 && n <= r.lines.size()) {
        const Line& src = r.lines[n - 1];
        out << r.files[src.file] << ":" << src.number << ": " << kind << ": " << m[3].str() << "\n";
        continue;
      }
    }
    if (!line.empty() && line.find(".resolved.comp") == std::string::npos) out << line << "\n";
  }
  return out.str();
}

std::string cpp_string_literal(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '\\': out += "\\\\"; break;
      case '"': out += "\\\""; break;
      case '\n': out += "\\n\"\n\""; break;
      case '\t': out += "\\t"; break;
      default: out += c;
    }
  }
  return out + "\"";
}

int embed(const std::map<std::string, std::string>& args) {
  for (const char* key : {"--root", "--in", "--name", "--out", "--glslang"}) {
    if (!args.count(key)) {
      std::cerr << "hoplan_shader_tool: missing " << key << "\n";
      return 2;
    }
  }
  const fs::path root = fs::weakly_canonical(args.at("--root"));
  const fs::path in = args.at("--in");
  const std::string name = args.at("--name");
  const fs::path out = args.at("--out");

  Resolved r;
  std::set<fs::path> seen;
  std::vector<fs::path> stack;
  std::string error;
  if (!resolve(in, root, r, seen, stack, error)) {
    std::cerr << error << "\n";
    return 1;
  }
  if (r.lines.empty() || r.lines.front().text.rfind("#version", 0) != 0) {
    std::cerr << r.files[0] << ":1: error: a shader must start with its #version line\n";
    return 1;
  }
  std::string source;
  for (const auto& l : r.lines) source += l.text + "\n";

  // Validate exactly the text that will be embedded.
  const fs::path resolved_path = fs::path(out).replace_extension(".resolved.comp");
  {
    std::ofstream f(resolved_path);
    f << source;
  }
  int status = 0;
  const std::string log =
      run_capture("\"" + args.at("--glslang") + "\" -S comp \"" + resolved_path.string() + "\"", status);
  if (status != 0) {
    std::cerr << map_diagnostics(log, r);
    std::cerr << r.files[0] << ": error: GLSL validation failed (glslangValidator)\n";
    fs::remove(out);
    return 1;
  }

  std::ostringstream cpp;
  cpp << "// Generated by hoplan_shader_tool from " << r.files[0] << ". Do not edit.\n"
      << "#include \"host/gl/embedded_shader.h\"\n\nnamespace {\n"
      << "const char* const files[] = {";
  for (const auto& f : r.files) cpp << cpp_string_literal(f) << ", ";
  cpp << "};\nconst std::uint16_t line_file[] = {";
  for (const auto& l : r.lines) cpp << l.file << ",";
  cpp << "};\nconst std::uint32_t line_number[] = {";
  for (const auto& l : r.lines) cpp << l.number << ",";
  cpp << "};\nconst char source[] =\n" << cpp_string_literal(source) << ";\n}  // namespace\n\n"
      << "extern const hoplan::gl::EmbeddedShader hoplan_shader_" << name << ";\n"
      << "const hoplan::gl::EmbeddedShader hoplan_shader_" << name << " = {\"" << name
      << "\", source, files, line_file, line_number, " << r.lines.size() << "};\n";
  // Write to a temporary name and rename, so a failed build leaves nothing half-written.
  const fs::path tmp = fs::path(out).concat(".tmp");
  {
    std::ofstream f(tmp);
    f << cpp.str();
    if (!f) {
      std::cerr << out.string() << ": cannot write\n";
      return 1;
    }
  }
  fs::rename(tmp, out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) != "embed") {
    std::cerr << "usage: hoplan_shader_tool embed --root DIR --in FILE --name NAME --out OUT.cpp "
                 "--glslang PATH\n";
    return 2;
  }
  std::map<std::string, std::string> args;
  for (int i = 2; i + 1 < argc; i += 2) args[argv[i]] = argv[i + 1];
  try {
    return embed(args);
  } catch (const std::exception& e) {
    std::cerr << "hoplan_shader_tool: " << e.what() << "\n";
    return 1;
  }
}

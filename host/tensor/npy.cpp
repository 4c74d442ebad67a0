#include "host/tensor/npy.h"
#include "host/io/atomic_file.h"

#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <stdexcept>

namespace hoplan {

void save_npy(const std::string& path, const Tensor& t) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (";
  for (int d : t.shape()) header += std::to_string(d) + ", ";
  header += "), }";
  // Pad so the data starts on a 64-byte boundary; the header ends with '\n'.
  const std::size_t preamble = 10;
  while ((preamble + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string bytes("\x93NUMPY\x01\x00", 8);
  const std::uint16_t len = static_cast<std::uint16_t>(header.size());
  bytes += static_cast<char>(len & 0xff);
  bytes += static_cast<char>(len >> 8);
  bytes += header;
  bytes.append(reinterpret_cast<const char*>(t.data()), t.size() * sizeof(float));
  io::write_file_atomic(path, bytes);
}

Tensor load_npy(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path + ": cannot open");
  char magic[8];
  f.read(magic, 8);
  if (!f || std::string(magic, 6) != "\x93NUMPY") throw std::runtime_error(path + ": not a .npy file (bad magic)");
  std::uint32_t len = 0;
  if (magic[6] == 1) {
    unsigned char b[2];
    f.read(reinterpret_cast<char*>(b), 2);
    len = b[0] | (b[1] << 8);
  } else {
    unsigned char b[4];
    f.read(reinterpret_cast<char*>(b), 4);
    len = b[0] | (b[1] << 8) | (b[2] << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
  }
  std::string header(len, '\0');
  f.read(header.data(), len);
  if (!f) throw std::runtime_error(path + ": truncated header");
  if (header.find("'descr': '<f4'") == std::string::npos) {
    throw std::runtime_error(path + ": field 'descr' must be '<f4' (little-endian float32)");
  }
  if (header.find("'fortran_order': False") == std::string::npos) {
    throw std::runtime_error(path + ": field 'fortran_order' must be False (C order)");
  }
  std::smatch m;
  static const std::regex shape_re(R"('shape': \(([^)]*)\))");
  if (!std::regex_search(header, m, shape_re)) throw std::runtime_error(path + ": no 'shape' field");
  std::vector<int> dims;
  static const std::regex num_re(R"(\d+)");
  const std::string dims_text = m[1].str();
  for (auto it = std::sregex_iterator(dims_text.begin(), dims_text.end(), num_re); it != std::sregex_iterator(); ++it) {
    dims.push_back(std::stoi(it->str()));
  }
  if (dims.empty() || dims.size() > 4) {
    throw std::runtime_error(path + ": field 'shape' must have rank 1..4, got " + std::to_string(dims.size()));
  }
  Shape s{1, 1, 1, 1};
  for (std::size_t i = 0; i < dims.size(); ++i) s[4 - dims.size() + i] = dims[i];
  Tensor t(s);
  f.read(reinterpret_cast<char*>(t.data()), static_cast<std::streamsize>(t.size() * sizeof(float)));
  if (!f) {
    throw std::runtime_error(path + ": data truncated: expected " + std::to_string(t.size() * 4) + " bytes for shape " +
                             shape_string(s));
  }
  return t;
}

}  // namespace hoplan

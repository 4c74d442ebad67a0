#include "host/tensor/npy.h"

#include <cctype>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>
#include <vector>

#include "host/io/atomic_file.h"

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

namespace {

// The .npy header is a Python dict literal: {'descr': '<f4', 'fortran_order': False,
// 'shape': (1, 6, 224, 224), }. Parsed as one, so a value cannot be found inside another.
struct NpyHeader {
  std::string descr;
  std::optional<bool> fortran_order;
  std::optional<std::vector<std::int64_t>> shape;
};

NpyHeader parse_npy_header(const std::string& path, const std::string& h) {
  std::size_t i = 0;
  auto fail = [&](const std::string& what) -> void { throw std::runtime_error(path + ": header: " + what + " (at byte " + std::to_string(i) + ")"); };
  auto skip = [&] {
    while (i < h.size() && (h[i] == ' ' || h[i] == '\n' || h[i] == '\t')) ++i;
  };
  auto expect = [&](char c) {
    skip();
    if (i >= h.size() || h[i] != c) fail(std::string("expected '") + c + "'");
    ++i;
  };
  auto string_literal = [&] {
    skip();
    if (i >= h.size() || (h[i] != '\'' && h[i] != '"')) fail("expected a quoted string");
    const char q = h[i++];
    const std::size_t end = h.find(q, i);
    if (end == std::string::npos) fail("unterminated string");
    std::string v = h.substr(i, end - i);
    i = end + 1;
    return v;
  };
  NpyHeader out;
  expect('{');
  for (;;) {
    skip();
    if (i < h.size() && h[i] == '}') break;
    const std::string key = string_literal();
    expect(':');
    skip();
    if (key == "descr") {
      out.descr = string_literal();
    } else if (key == "fortran_order") {
      if (h.compare(i, 5, "False") == 0) out.fortran_order = false, i += 5;
      else if (h.compare(i, 4, "True") == 0) out.fortran_order = true, i += 4;
      else fail("field 'fortran_order' must be True or False");
    } else if (key == "shape") {
      expect('(');
      std::vector<std::int64_t> dims;
      for (;;) {
        skip();
        if (i < h.size() && h[i] == ')') break;
        if (i >= h.size() || !std::isdigit(static_cast<unsigned char>(h[i]))) fail("field 'shape' must hold non-negative integers");
        std::int64_t v = 0;
        while (i < h.size() && std::isdigit(static_cast<unsigned char>(h[i]))) {
          v = v * 10 + (h[i++] - '0');
          if (v > std::numeric_limits<std::int32_t>::max()) fail("a dimension of 'shape' exceeds 2^31 - 1");
        }
        dims.push_back(v);
        skip();
        if (i < h.size() && h[i] == ',') ++i;
        else if (i >= h.size() || h[i] != ')') fail("expected ',' or ')' in 'shape'");
      }
      ++i;
      out.shape = dims;
    } else {
      fail("unknown field '" + key + "'");
    }
    skip();
    if (i < h.size() && h[i] == ',') ++i;
    else if (i >= h.size() || h[i] != '}') fail("expected ',' or '}'");
  }
  return out;
}

}  // namespace

Tensor load_npy(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path + ": cannot open");
  std::error_code ec;
  const std::uintmax_t file_size = std::filesystem::file_size(path, ec);
  if (ec) throw std::runtime_error(path + ": cannot read its size: " + ec.message());
  char magic[8];
  f.read(magic, 8);
  if (!f || std::string(magic, 6) != "\x93NUMPY") throw std::runtime_error(path + ": not a .npy file (bad magic)");
  if (magic[6] != 1 && magic[6] != 2 && magic[6] != 3) throw std::runtime_error(path + ": unsupported .npy version " + std::to_string(magic[6]));
  std::uint32_t len = 0;
  std::size_t preamble = 10;
  if (magic[6] == 1) {
    unsigned char b[2] = {0, 0};
    f.read(reinterpret_cast<char*>(b), 2);
    len = b[0] | (b[1] << 8);
  } else {
    unsigned char b[4] = {0, 0, 0, 0};
    f.read(reinterpret_cast<char*>(b), 4);
    len = b[0] | (b[1] << 8) | (b[2] << 16) | (static_cast<std::uint32_t>(b[3]) << 24);
    preamble = 12;
  }
  if (!f || preamble + len > file_size)
    throw std::runtime_error(path + ": truncated header (" + std::to_string(len) + " bytes claimed, the file has " + std::to_string(file_size) + ")");
  std::string header(len, '\0');
  f.read(header.data(), len);
  if (!f) throw std::runtime_error(path + ": truncated header");
  const NpyHeader h = parse_npy_header(path, header);
  if (h.descr != "<f4") throw std::runtime_error(path + ": field 'descr' must be '<f4' (little-endian float32), got '" + h.descr + "'");
  if (!h.fortran_order || *h.fortran_order) throw std::runtime_error(path + ": field 'fortran_order' must be False (C order)");
  if (!h.shape) throw std::runtime_error(path + ": no 'shape' field");
  const auto& dims = *h.shape;
  if (dims.empty() || dims.size() > 4) {
    throw std::runtime_error(path + ": field 'shape' must have rank 1..4, got " + std::to_string(dims.size()));
  }
  Shape s{1, 1, 1, 1};
  std::uintmax_t count = 1;
  for (std::size_t i = 0; i < dims.size(); ++i) {
    s[4 - dims.size() + i] = static_cast<int>(dims[i]);
    // Capped past the file's size (no overflow): more than the file holds is all we need to know.
    if (__builtin_mul_overflow(count, static_cast<std::uintmax_t>(dims[i]), &count) || count > file_size) count = file_size + 1;
  }
  // The data must be in the file before anything is allocated for it.
  if (count * 4 != file_size - preamble - len) {
    throw std::runtime_error(path + ": data truncated or oversized: shape " + shape_string(s) + " needs " +
                             (count > file_size ? std::string("more bytes than the file holds") : std::to_string(count * 4) + " bytes") + ", the file holds " +
                             std::to_string(file_size - preamble - len));
  }
  Tensor t(s);
  f.read(reinterpret_cast<char*>(t.data()), static_cast<std::streamsize>(t.size() * sizeof(float)));
  if (!f) throw std::runtime_error(path + ": data truncated: expected " + std::to_string(t.size() * 4) + " bytes for shape " + shape_string(s));
  return t;
}

}  // namespace hoplan

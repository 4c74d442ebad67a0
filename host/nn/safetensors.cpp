#include "host/nn/safetensors.h"
#include "host/io/atomic_file.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <utility>

namespace hoplan::nn {
namespace {

std::size_t dtype_size(const std::string& d) {
  if (d == "F32" || d == "I32" || d == "U32") return 4;
  if (d == "F16" || d == "BF16" || d == "I16" || d == "U16") return 2;
  if (d == "F64" || d == "I64" || d == "U64") return 8;
  if (d == "I8" || d == "U8" || d == "BOOL" || d == "F8_E4M3" || d == "F8_E5M2") return 1;
  return 0;
}

std::string shape_text(const std::vector<std::int64_t>& s) {
  std::string t = "[";
  for (std::size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
  return t + "]";
}

}  // namespace

float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  const std::uint32_t exp = (h >> 10) & 0x1fu, mant = h & 0x3ffu;
  std::uint32_t bits;
  if (exp == 0) {
    if (mant == 0) {
      bits = sign;
    } else {  // subnormal: value = mant * 2^-24, exactly representable in float
      const float v = static_cast<float>(mant) * 0x1p-24f;
      std::memcpy(&bits, &v, 4);
      bits |= sign;
    }
  } else if (exp == 31) {
    bits = sign | 0x7f800000u | (mant << 13);
  } else {
    bits = sign | ((exp + 112) << 23) | (mant << 13);
  }
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

float bfloat16_to_float(std::uint16_t b) {
  const std::uint32_t bits = static_cast<std::uint32_t>(b) << 16;
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

SafeTensors SafeTensors::open(const std::string& path) {
  SafeTensors st;
  st.path_ = path;
  auto fail = [&](const std::string& what) { throw SafetensorsError(path + ": " + what); };
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) fail(std::string("cannot open: ") + std::strerror(errno));
  struct stat sb {};
  if (fstat(fd, &sb) != 0) {
    ::close(fd);
    fail("cannot stat");
  }
  const std::size_t size = static_cast<std::size_t>(sb.st_size);
  if (size < 8) {
    ::close(fd);
    fail("not a safetensors file: " + std::to_string(size) + " bytes, shorter than the 8-byte header length");
  }
  void* map = mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (map == MAP_FAILED) fail("mmap failed");
  st.map_ = map;
  st.map_size_ = size;
  const auto* bytes = static_cast<const std::uint8_t*>(map);
  std::uint64_t header_len = 0;
  for (int i = 7; i >= 0; --i) header_len = (header_len << 8) | bytes[i];
  if (header_len > size - 8) {
    fail("truncated or not safetensors: header length " + std::to_string(header_len) + " exceeds the file's " +
         std::to_string(size - 8) + " remaining bytes");
  }
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes + 8, bytes + 8 + header_len);
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("header is not valid JSON: ") + e.what());
  }
  if (!header.is_object()) fail("header is not a JSON object");
  st.data_ = bytes + 8 + header_len;
  st.data_size_ = size - 8 - header_len;
  for (auto it = header.begin(); it != header.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (it->is_object()) {
        for (auto m = it->begin(); m != it->end(); ++m) st.metadata_[m.key()] = m->is_string() ? m->get<std::string>() : m->dump();
      }
      continue;
    }
    const std::string& name = it.key();
    const auto& j = *it;
    auto bad = [&](const std::string& what) { fail("tensor '" + name + "': " + what); };
    if (!j.is_object() || !j.contains("dtype") || !j.contains("shape") || !j.contains("data_offsets")) {
      bad("needs dtype, shape and data_offsets");
    }
    Info info;
    info.dtype = j.at("dtype").is_string() ? j.at("dtype").get<std::string>() : "";
    const std::size_t elem = dtype_size(info.dtype);
    if (elem == 0) bad("unknown dtype '" + j.at("dtype").dump() + "'");
    if (!j.at("shape").is_array()) bad("shape must be an array");
    // The element and byte counts in overflow-checked arithmetic: a shape such as
    // [2^62, 4] must be refused, not wrapped into a small number that happens to fit.
    std::size_t count = 1;
    bool overflow = false;
    for (const auto& d : j.at("shape")) {
      if (!d.is_number_integer() || d.get<std::int64_t>() < 0) bad("shape must be non-negative integers");
      info.shape.push_back(d.get<std::int64_t>());
      overflow = overflow || __builtin_mul_overflow(count, static_cast<std::size_t>(info.shape.back()), &count);
    }
    std::size_t needed = 0;
    if (overflow || __builtin_mul_overflow(count, elem, &needed)) bad("shape " + shape_text(info.shape) + " is too large to address");
    const auto& off = j.at("data_offsets");
    if (!off.is_array() || off.size() != 2 || !off[0].is_number_unsigned() || !off[1].is_number_unsigned()) {
      bad("data_offsets must be [begin, end]");
    }
    info.begin = off[0].get<std::size_t>();
    info.end = off[1].get<std::size_t>();
    if (info.begin > info.end || info.end > st.data_size_) {
      bad("data_offsets [" + std::to_string(info.begin) + ", " + std::to_string(info.end) + "] lie outside the " +
          std::to_string(st.data_size_) + "-byte data section (truncated file?)");
    }
    if (info.end - info.begin != needed) {
      bad("shape " + shape_text(info.shape) + " of " + info.dtype + " needs " + std::to_string(needed) +
          " bytes, data_offsets give " + std::to_string(info.end - info.begin));
    }
    st.tensors_.emplace(name, std::move(info));
  }
  return st;
}

SafeTensors::SafeTensors(SafeTensors&& o) noexcept { *this = std::move(o); }

SafeTensors& SafeTensors::operator=(SafeTensors&& o) noexcept {
  if (this != &o) {
    if (map_) munmap(map_, map_size_);
    path_ = std::move(o.path_);
    data_ = std::exchange(o.data_, nullptr);
    data_size_ = std::exchange(o.data_size_, 0);
    map_ = std::exchange(o.map_, nullptr);
    map_size_ = std::exchange(o.map_size_, 0);
    tensors_ = std::move(o.tensors_);
    metadata_ = std::move(o.metadata_);
  }
  return *this;
}

SafeTensors::~SafeTensors() {
  if (map_) munmap(map_, map_size_);
}

std::vector<std::string> SafeTensors::names() const {
  std::vector<std::string> out;
  for (const auto& [k, v] : tensors_) out.push_back(k);
  return out;
}

const SafeTensors::Info& SafeTensors::info(const std::string& name) const {
  auto it = tensors_.find(name);
  if (it == tensors_.end()) throw SafetensorsError(path_ + ": no tensor '" + name + "'");
  return it->second;
}

FloatArray SafeTensors::read(const std::string& name, bool check_finite) const {
  const Info& i = info(name);
  FloatArray out;
  out.shape = i.shape;
  const std::uint8_t* p = data_ + i.begin;
  const std::size_t bytes = i.end - i.begin;
  if (i.dtype == "F32") {
    out.data.resize(bytes / 4);
    if (bytes > 0) std::memcpy(out.data.data(), p, bytes);  // little-endian host (x86-64, aarch64); an empty vector's data() may be null
  } else if (i.dtype == "F16" || i.dtype == "BF16") {
    out.data.resize(bytes / 2);
    for (std::size_t k = 0; k < out.data.size(); ++k) {
      const std::uint16_t v = static_cast<std::uint16_t>(p[2 * k] | (p[2 * k + 1] << 8));
      out.data[k] = i.dtype == "F16" ? half_to_float(v) : bfloat16_to_float(v);
    }
  } else {
    throw SafetensorsError(path_ + ": tensor '" + name + "' is " + i.dtype + "; weights must be F32, F16 or BF16");
  }
  if (check_finite) {
    for (std::size_t k = 0; k < out.data.size(); ++k) {
      if (!std::isfinite(out.data[k])) {
        throw SafetensorsError(path_ + ": tensor '" + name + "' holds " + (std::isnan(out.data[k]) ? "NaN" : "Inf") +
                               " at flat index " + std::to_string(k));
      }
    }
  }
  return out;
}

void SafeTensors::check(const std::map<std::string, std::vector<std::int64_t>>& expected) const {
  std::string missing, unexpected, shapes;
  for (const auto& [name, shape] : expected) {
    auto it = tensors_.find(name);
    if (it == tensors_.end()) {
      missing += "\n  " + name + " " + shape_text(shape);
    } else if (it->second.shape != shape) {
      shapes += "\n  " + name + ": " + shape_text(it->second.shape) + ", expected " + shape_text(shape);
    }
  }
  for (const auto& [name, info] : tensors_) {
    if (!expected.count(name)) unexpected += "\n  " + name + " " + shape_text(info.shape);
  }
  if (missing.empty() && unexpected.empty() && shapes.empty()) return;
  std::string msg = path_ + ": the weights do not match the model:";
  if (!missing.empty()) msg += "\nmissing tensors:" + missing;
  if (!unexpected.empty()) msg += "\nunexpected tensors:" + unexpected;
  if (!shapes.empty()) msg += "\nwrongly shaped tensors:" + shapes;
  throw SafetensorsError(msg);
}

void write_safetensors(const std::string& path, const std::map<std::string, FloatArray>& tensors,
                       const std::map<std::string, std::string>& metadata) {
  nlohmann::json header = nlohmann::json::object();
  std::size_t offset = 0;
  for (const auto& [name, t] : tensors) {
    std::size_t count = 1;
    for (auto d : t.shape) count *= static_cast<std::size_t>(d);
    if (count != t.data.size()) throw SafetensorsError(path + ": tensor '" + name + "': shape does not match its data");
    header[name] = {{"dtype", "F32"}, {"shape", t.shape}, {"data_offsets", {offset, offset + 4 * count}}};
    offset += 4 * count;
  }
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::string text = header.dump();
  while ((8 + text.size()) % 8 != 0) text += ' ';  // align the data section
  std::string bytes;
  const std::uint64_t n = text.size();
  for (int i = 0; i < 8; ++i) bytes += static_cast<char>((n >> (8 * i)) & 0xff);
  bytes += text;
  for (const auto& [name, t] : tensors) bytes.append(reinterpret_cast<const char*>(t.data.data()), t.data.size() * 4);
  try {
    io::write_file_atomic(path, bytes);
  } catch (const std::runtime_error& e) {
    throw SafetensorsError(e.what());
  }
}

}  // namespace hoplan::nn

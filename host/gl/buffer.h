#pragma once
// Shader storage buffers, and tensors living in them.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "host/gl/gl_api.h"

namespace hoplan::gl {

class Buffer {
 public:
  Buffer() = default;
  explicit Buffer(std::size_t bytes);
  ~Buffer();
  Buffer(Buffer&& o) noexcept;
  Buffer& operator=(Buffer&& o) noexcept;
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;

  GLuint id() const { return id_; }
  std::size_t bytes() const { return bytes_; }

  // Grows (never shrinks) the storage; contents are undefined after a reallocation.
  void reserve(std::size_t bytes);
  void upload(const void* data, std::size_t bytes, std::size_t offset = 0);
  // reserve + upload: the buffer then holds (at least) these bytes.
  void assign(const void* data, std::size_t bytes) {
    reserve(bytes);
    upload(data, bytes);
  }
  template <typename T>
  void upload(std::span<const T> data) {
    reserve(data.size_bytes());
    upload(data.data(), data.size_bytes());
  }
  // Reads back after the barrier that makes shader writes visible to glGetBufferSubData.
  void download(void* data, std::size_t bytes, std::size_t offset = 0) const;
  void fill_zero();
  // Sets `bytes` from `offset` (multiples of 4) on the device: to zero, or to a float value
  // repeated. Ordered after earlier shader writes; nothing crosses the bus.
  void fill_zero(std::size_t offset, std::size_t bytes);
  void fill_float(float value, std::size_t offset, std::size_t bytes);
  // Copies bytes on the device (glCopyBufferSubData, after earlier shader writes): nothing
  // crosses the bus.
  void copy_to(Buffer& dst, std::size_t src_offset, std::size_t dst_offset, std::size_t bytes) const;
  // Binds to an SSBO binding point; throws if larger than GL_MAX_SHADER_STORAGE_BLOCK_SIZE.
  void bind(GLuint binding, std::int64_t max_ssbo_size) const;
  // Binds bytes [offset, offset + bytes) only (offset a multiple of
  // GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT, bytes > 0).
  void bind_range(GLuint binding, std::size_t offset, std::size_t bytes, std::int64_t max_ssbo_size) const;

 private:
  GLuint id_ = 0;
  std::size_t bytes_ = 0;
};

// A part of a buffer bound as one SSBO (bytes == 0: the whole buffer).
struct BufferRange {
  const Buffer* buffer = nullptr;
  std::size_t offset = 0, bytes = 0;
};
inline BufferRange whole(const Buffer& b) { return {&b, 0, 0}; }

// Several arrays in one buffer, so that they cross the bus in one upload: packed on the host
// at offsets that SSBO range bindings accept, sent together, then bound part by part.
class PackedUpload {
 public:
  // `alignment`: GL_SHADER_STORAGE_BUFFER_OFFSET_ALIGNMENT (Limits::ssbo_offset_alignment).
  void clear(std::size_t alignment);
  // Appends `bytes` (at least 4 are reserved: empty arrays stay bindable); returns the offset.
  std::size_t add(const void* data, std::size_t bytes);
  template <typename T>
  std::size_t add(std::span<const T> data) {
    return add(data.data(), data.size_bytes());
  }
  // The same, as the range of `into` (the buffer send() will fill) that a binding takes.
  BufferRange add_range(const Buffer& into, std::span<const std::byte> bytes) {
    return {&into, add(bytes.data(), bytes.size()), std::max<std::size_t>(bytes.size(), 4)};
  }
  std::size_t size() const { return host_.size(); }
  // One upload of everything added, into `to` (grown to fit).
  void send(Buffer& to) const;

 private:
  std::vector<std::byte> host_;  // kept between steps: no allocation once it has grown
  std::size_t alignment_ = 4;
};

// `at` rounded up to a multiple of `alignment`.
std::size_t aligned_offset(std::size_t at, std::size_t alignment);

// Every upload to and download from a Buffer on this thread (each thread drives its own GL
// context), counted so that tests and `HOPLAN_DEBUG_TRANSFERS=1` (each one printed to stderr)
// can say what crosses the bus per planner step.
struct TransferCounts {
  std::uint64_t uploads = 0, upload_bytes = 0, downloads = 0, download_bytes = 0;
};
TransferCounts transfer_counts();

enum class DType { F32, U8 };

// An NCHW tensor in an SSBO. U8 tensors are packed 4 per uint; shaders unpack.
struct GpuTensor {
  Buffer buffer;
  std::array<int, 4> shape{0, 0, 0, 0};
  DType dtype = DType::F32;
  std::size_t count() const {
    return static_cast<std::size_t>(shape[0]) * shape[1] * shape[2] * shape[3];
  }
  std::size_t bytes() const { return dtype == DType::F32 ? count() * 4 : (count() + 3) / 4 * 4; }
  void allocate(std::array<int, 4> s, DType t);
  void upload_f32(const float* data, std::array<int, 4> s);
  void upload_u8(const std::uint8_t* data, std::array<int, 4> s);
  void download_f32(float* data) const;
  void download_u8(std::uint8_t* data) const;
};

}  // namespace hoplan::gl

#include "host/gl/buffer.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

namespace hoplan::gl {
namespace {
thread_local TransferCounts transfers;

void count_transfer(bool up, GLuint id, std::size_t bytes) {
  static const bool debug = [] {
    const char* v = std::getenv("HOPLAN_DEBUG_TRANSFERS");
    return v && *v && std::string(v) != "0";
  }();
  (up ? transfers.uploads : transfers.downloads) += 1;
  (up ? transfers.upload_bytes : transfers.download_bytes) += bytes;
  if (debug) std::fprintf(stderr, "[transfer] %s buffer %u: %zu bytes\n", up ? "upload" : "download", id, bytes);
}
}  // namespace

TransferCounts transfer_counts() { return transfers; }

Buffer::Buffer(std::size_t bytes) { reserve(bytes); }

Buffer::~Buffer() {
  if (id_ && api().DeleteBuffers) api().DeleteBuffers(1, &id_);
}

Buffer::Buffer(Buffer&& o) noexcept : id_(std::exchange(o.id_, 0)), bytes_(std::exchange(o.bytes_, 0)) {}

Buffer& Buffer::operator=(Buffer&& o) noexcept {
  if (this != &o) {
    if (id_) api().DeleteBuffers(1, &id_);
    id_ = std::exchange(o.id_, 0);
    bytes_ = std::exchange(o.bytes_, 0);
  }
  return *this;
}

void Buffer::reserve(std::size_t bytes) {
  bytes = std::max<std::size_t>(bytes, 4);  // zero-sized SSBOs are not bindable
  if (id_ && bytes <= bytes_) return;
  Api& gl = api();
  if (!id_) gl.GenBuffers(1, &id_);
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, id_);
  gl.BufferData(GL_SHADER_STORAGE_BUFFER, static_cast<GLsizeiptr>(bytes), nullptr, GL_DYNAMIC_COPY);
  check_error("glBufferData");
  bytes_ = bytes;
}

void Buffer::upload(const void* data, std::size_t bytes, std::size_t offset) {
  if (bytes == 0) return;
  if (offset + bytes > bytes_) throw std::out_of_range("Buffer::upload past the end of the buffer");
  Api& gl = api();
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, id_);
  gl.BufferSubData(GL_SHADER_STORAGE_BUFFER, static_cast<GLintptr>(offset), static_cast<GLsizeiptr>(bytes), data);
  check_error("glBufferSubData");
  count_transfer(true, id_, bytes);
}

void Buffer::download(void* data, std::size_t bytes, std::size_t offset) const {
  if (bytes == 0) return;
  if (offset + bytes > bytes_) throw std::out_of_range("Buffer::download past the end of the buffer");
  Api& gl = api();
  gl.MemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, id_);
  gl.GetBufferSubData(GL_SHADER_STORAGE_BUFFER, static_cast<GLintptr>(offset), static_cast<GLsizeiptr>(bytes), data);
  check_error("glGetBufferSubData");
  count_transfer(false, id_, bytes);
}

void Buffer::fill_zero() { fill_float(0.0f, 0, bytes_); }

void Buffer::fill_zero(std::size_t offset, std::size_t bytes) { fill_float(0.0f, offset, bytes); }

void Buffer::fill_float(float value, std::size_t offset, std::size_t bytes) {
  if (bytes == 0) return;
  if (offset % 4 != 0 || bytes % 4 != 0 || offset + bytes > bytes_)
    throw std::out_of_range("Buffer::fill: " + std::to_string(bytes) + " bytes at " + std::to_string(offset) + " in a buffer of " +
                            std::to_string(bytes_));
  Api& gl = api();
  // Buffer updates wait on the shader writes before the barrier (glMemoryBarrier).
  gl.MemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  gl.BindBuffer(GL_SHADER_STORAGE_BUFFER, id_);
  gl.ClearBufferSubData(GL_SHADER_STORAGE_BUFFER, GL_R32F, static_cast<GLintptr>(offset), static_cast<GLsizeiptr>(bytes), GL_RED, GL_FLOAT,
                        &value);
  check_error("glClearBufferSubData");
}

void Buffer::bind(GLuint binding, std::int64_t max_ssbo_size) const {
  if (static_cast<std::int64_t>(bytes_) > max_ssbo_size) {
    throw std::runtime_error("buffer of " + std::to_string(bytes_) +
                             " bytes exceeds this GL's GL_MAX_SHADER_STORAGE_BLOCK_SIZE of " +
                             std::to_string(max_ssbo_size));
  }
  api().BindBufferBase(GL_SHADER_STORAGE_BUFFER, binding, id_);
}

void Buffer::copy_to(Buffer& dst, std::size_t src_offset, std::size_t dst_offset, std::size_t bytes) const {
  if (bytes == 0) return;
  if (src_offset + bytes > bytes_ || dst_offset + bytes > dst.bytes_) throw std::out_of_range("Buffer::copy_to outside a buffer");
  Api& gl = api();
  gl.MemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  gl.BindBuffer(GL_COPY_READ_BUFFER, id_);
  gl.BindBuffer(GL_COPY_WRITE_BUFFER, dst.id_);
  gl.CopyBufferSubData(GL_COPY_READ_BUFFER, GL_COPY_WRITE_BUFFER, static_cast<GLintptr>(src_offset), static_cast<GLintptr>(dst_offset),
                       static_cast<GLsizeiptr>(bytes));
  check_error("glCopyBufferSubData");
}

void Buffer::bind_range(GLuint binding, std::size_t offset, std::size_t bytes, std::int64_t max_ssbo_size) const {
  if (bytes == 0 || offset + bytes > bytes_) throw std::out_of_range("Buffer::bind_range outside the buffer");
  if (static_cast<std::int64_t>(bytes) > max_ssbo_size) {
    throw std::runtime_error("buffer range of " + std::to_string(bytes) + " bytes exceeds this GL's GL_MAX_SHADER_STORAGE_BLOCK_SIZE of " +
                             std::to_string(max_ssbo_size));
  }
  api().BindBufferRange(GL_SHADER_STORAGE_BUFFER, binding, id_, static_cast<GLintptr>(offset), static_cast<GLsizeiptr>(bytes));
  check_error("glBindBufferRange");
}

std::size_t aligned_offset(std::size_t at, std::size_t alignment) { return (at + alignment - 1) / alignment * alignment; }

void PackedUpload::clear(std::size_t alignment) {
  host_.clear();
  alignment_ = std::max<std::size_t>(alignment, 4);
}

std::size_t PackedUpload::add(const void* data, std::size_t bytes) {
  const std::size_t offset = aligned_offset(host_.size(), alignment_);
  host_.resize(offset + std::max<std::size_t>(bytes, 4));
  if (bytes > 0) std::memcpy(host_.data() + offset, data, bytes);
  return offset;
}

void PackedUpload::send(Buffer& to) const {
  to.reserve(host_.size());
  to.upload(host_.data(), host_.size());
}

void GpuTensor::allocate(std::array<int, 4> s, DType t) {
  shape = s;
  dtype = t;
  buffer.reserve(bytes());
}

void GpuTensor::upload_f32(const float* data, std::array<int, 4> s) {
  allocate(s, DType::F32);
  buffer.upload(data, count() * 4);
}

void GpuTensor::upload_u8(const std::uint8_t* data, std::array<int, 4> s) {
  allocate(s, DType::U8);
  buffer.upload(data, count());
}

void GpuTensor::download_f32(float* data) const {
  if (dtype != DType::F32) throw std::logic_error("GpuTensor::download_f32 on a u8 tensor");
  buffer.download(data, count() * 4);
}

void GpuTensor::download_u8(std::uint8_t* data) const {
  if (dtype != DType::U8) throw std::logic_error("GpuTensor::download_u8 on an f32 tensor");
  buffer.download(data, count());
}

}  // namespace hoplan::gl

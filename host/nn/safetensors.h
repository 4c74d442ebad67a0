#pragma once
// .safetensors weights (the format PyTorch users export with safetensors.torch.save_file):
// an 8-byte little-endian header length, a JSON header {name: {dtype, shape,
// data_offsets}} and the raw little-endian data. Read memory-mapped; F32, F16 and BF16
// are read as float32. Every problem is one error naming the file and the tensor.
#include <cstdint>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace hoplan::nn {

class SafetensorsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct FloatArray {
  std::vector<std::int64_t> shape;
  std::vector<float> data;
};

class SafeTensors {
 public:
  struct Info {
    std::string dtype;  // "F32", "F16", "BF16", or another safetensors dtype (unsupported)
    std::vector<std::int64_t> shape;
    std::size_t begin = 0, end = 0;  // byte offsets into the data section
  };

  // Maps the file and validates the header (sizes, offsets, dtypes).
  static SafeTensors open(const std::string& path);
  SafeTensors(SafeTensors&&) noexcept;
  SafeTensors& operator=(SafeTensors&&) noexcept;
  ~SafeTensors();

  const std::string& path() const { return path_; }
  std::vector<std::string> names() const;
  bool contains(const std::string& name) const { return tensors_.count(name) != 0; }
  const Info& info(const std::string& name) const;
  const std::map<std::string, std::string>& metadata() const { return metadata_; }

  // The tensor as float32; with check_finite, NaN or Inf is an error naming the tensor.
  FloatArray read(const std::string& name, bool check_finite = true) const;

  // Compares with the expected names and shapes: missing, unexpected and wrongly shaped
  // tensors are all listed, by name, in one SafetensorsError.
  void check(const std::map<std::string, std::vector<std::int64_t>>& expected) const;

 private:
  SafeTensors() = default;
  std::string path_;
  const std::uint8_t* data_ = nullptr;  // start of the data section
  std::size_t data_size_ = 0;
  void* map_ = nullptr;
  std::size_t map_size_ = 0;
  std::map<std::string, Info> tensors_;
  std::map<std::string, std::string> metadata_;
};

// Writes float32 tensors (atomically: temporary name, then rename).
void write_safetensors(const std::string& path, const std::map<std::string, FloatArray>& tensors,
                       const std::map<std::string, std::string>& metadata = {});

// IEEE half and bfloat16 to float (exact; subnormals, infinities and NaN kept).
float half_to_float(std::uint16_t h);
float bfloat16_to_float(std::uint16_t b);

}  // namespace hoplan::nn

#pragma once
// Owning dense row-major NCHW float32 tensors; views for the kernels.
#include <array>
#include <cstddef>
#include <string>
#include <vector>

#include "kernels/tensor_view.h"

namespace hoplan {

using Shape = std::array<int, 4>;  // N, C, H, W

std::string shape_string(const Shape& s);
std::size_t shape_count(const Shape& s);

class Tensor {
 public:
  Tensor() = default;
  explicit Tensor(Shape shape, float fill = 0.0f) : shape_(shape), data_(shape_count(shape), fill) {}

  const Shape& shape() const { return shape_; }
  std::size_t size() const { return data_.size(); }
  float* data() { return data_.data(); }
  const float* data() const { return data_.data(); }
  std::vector<float>& storage() { return data_; }
  const std::vector<float>& storage() const { return data_; }

  // Reshapes, reusing the allocation when it is large enough.
  void resize(Shape shape) {
    shape_ = shape;
    data_.resize(shape_count(shape));
  }
  void fill(float v) { std::fill(data_.begin(), data_.end(), v); }

  kernels::TensorViewF view() { return {data_.data(), shape_}; }
  kernels::ConstTensorViewF view() const { return {data_.data(), shape_}; }
  float& at(int n, int c, int h, int w) { return view().at(n, c, h, w); }
  float at(int n, int c, int h, int w) const { return view().at(n, c, h, w); }

 private:
  Shape shape_{0, 0, 0, 0};
  std::vector<float> data_;
};

}  // namespace hoplan

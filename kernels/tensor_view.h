#pragma once
// Non-owning views of dense row-major NCHW tensors: what crosses every kernel's API.
// kernels/ depends on nothing of ours; host/tensor owns the storage.
#include <array>
#include <cassert>
#include <cstddef>
#include <cstdint>

namespace hoplan::kernels {

template <typename T>
struct TensorView {
  T* data = nullptr;
  std::array<int, 4> shape{0, 0, 0, 0};  // N, C, H, W

  // A mutable view converts to a read-only one.
  operator TensorView<const T>() const { return {data, shape}; }

  int n() const { return shape[0]; }
  int c() const { return shape[1]; }
  int h() const { return shape[2]; }
  int w() const { return shape[3]; }
  std::size_t size() const {
    return static_cast<std::size_t>(shape[0]) * shape[1] * shape[2] * shape[3];
  }
  std::size_t index(int ni, int ci, int yi, int xi) const {
    return ((static_cast<std::size_t>(ni) * shape[1] + ci) * shape[2] + yi) * shape[3] + xi;
  }
  T& at(int ni, int ci, int yi, int xi) const { return data[index(ni, ci, yi, xi)]; }
  // Pointer to row `yi` of plane (ni, ci).
  T* row(int ni, int ci, int yi) const { return data + index(ni, ci, yi, 0); }
};

using TensorViewF = TensorView<float>;
using ConstTensorViewF = TensorView<const float>;

}  // namespace hoplan::kernels

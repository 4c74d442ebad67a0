#pragma once
// NumPy .npy files (format 1.0/2.0, little-endian float32, C order) for tensors to and
// from tools. Shapes of rank 1..4 are read as NCHW padded with leading 1s.
#include <string>

#include "host/tensor/tensor.h"

namespace hoplan {

// Writes atomically (temporary name, then rename). Throws std::runtime_error naming the file.
void save_npy(const std::string& path, const Tensor& t);
// Throws std::runtime_error naming the file and what is wrong (dtype, order, size).
Tensor load_npy(const std::string& path);

}  // namespace hoplan

#include "host/tensor/tensor.h"

namespace hoplan {

std::string shape_string(const Shape& s) {
  return "[" + std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " + std::to_string(s[2]) + ", " +
         std::to_string(s[3]) + "]";
}

std::size_t shape_count(const Shape& s) {
  return static_cast<std::size_t>(s[0]) * s[1] * s[2] * s[3];
}

}  // namespace hoplan

#include "kernels/merge_occupancy.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace hoplan::kernels {
namespace {

std::string dims(const std::array<int, 4>& s) {
  return "[" + std::to_string(s[0]) + ", " + std::to_string(s[1]) + ", " + std::to_string(s[2]) + ", " +
         std::to_string(s[3]) + "]";
}

}  // namespace

void merge_occupancy_cpu(ConstTensorViewF agent, ConstTensorViewF st, ConstTensorViewF drivable, TensorViewF out) {
  const int t_count = agent.c(), h = agent.h(), w = agent.w();
  const std::array<int, 4> plane{1, 1, h, w};
  if (agent.n() != 1 || st.shape != plane || drivable.shape != plane || out.shape != agent.shape) {
    throw std::invalid_argument("merge_occupancy: expected agent [1, T, H, W], static and drivable [1, 1, H, W], "
                                "out like agent; got agent " + dims(agent.shape) + ", static " + dims(st.shape) +
                                ", drivable " + dims(drivable.shape) + ", out " + dims(out.shape));
  }
  const std::size_t n = static_cast<std::size_t>(h) * w;
  for (int t = 0; t < t_count; ++t) {
    const float* a = agent.data + static_cast<std::size_t>(t) * n;
    float* o = out.data + static_cast<std::size_t>(t) * n;
    for (std::size_t i = 0; i < n; ++i) o[i] = std::max(std::max(a[i], st.data[i]), 1.0f - drivable.data[i]);
  }
}

}  // namespace hoplan::kernels

#include "host/report/raster_image.h"

#include <algorithm>
#include <stdexcept>

namespace hoplan::report {
namespace {

std::uint8_t to_byte(double v) { return static_cast<std::uint8_t>(std::clamp(v, 0.0, 1.0) * 255.0 + 0.5); }

}  // namespace

RgbImage raster_picture(const Tensor& raster) {
  const Shape& s = raster.shape();
  if (s[0] != 1 || s[1] < 1) throw std::invalid_argument("raster_picture: expected [1, C, H, W], got " + shape_string(s));
  const int c = s[1], h = s[2], w = s[3];
  const int scale = 2;
  const int panels_per_row = (c + 1) / 2;
  const int gap = 4;
  RgbImage img(w * scale + gap + panels_per_row * (w + gap), std::max(h * scale, 2 * h + gap), 32);
  // Composite, painted in channel order so later layers sit on top.
  const double colours[6][3] = {{0.2, 0.9, 0.3}, {1.0, 0.55, 0.1}, {0.45, 0.45, 0.45},
                                {0.95, 0.95, 0.95}, {0.25, 0.45, 1.0}, {0, 0, 0}};
  const int layer_order[] = {2, 4, 3, 1, 0};
  for (int y = 0; y < h * scale; ++y) {
    for (int x = 0; x < w * scale; ++x) {
      double rgb[3] = {0.08, 0.08, 0.1};
      for (int ch : layer_order) {
        if (ch >= c) continue;
        const double a = std::clamp<double>(raster.at(0, ch, y / scale, x / scale), 0.0, 1.0) * (ch == 4 ? 0.6 : 1.0);
        for (int k = 0; k < 3; ++k) rgb[k] = rgb[k] * (1 - a) + colours[ch][k] * a;
      }
      std::uint8_t* p = img.at(x, y);
      for (int k = 0; k < 3; ++k) p[k] = to_byte(rgb[k]);
    }
  }
  for (int ch = 0; ch < c; ++ch) {
    const int ox = w * scale + gap + (ch % panels_per_row) * (w + gap);
    const int oy = (ch / panels_per_row) * (h + gap);
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        if (oy + y >= img.height) continue;
        std::uint8_t* p = img.at(ox + x, oy + y);
        p[0] = p[1] = p[2] = to_byte(raster.at(0, ch, y, x));
      }
    }
  }
  return img;
}

}  // namespace hoplan::report

#pragma once
// PNG output (libpng), written atomically: temporary name, then rename.
#include <cstdint>
#include <string>
#include <vector>

namespace hoplan::report {

struct RgbImage {
  int width = 0, height = 0;
  std::vector<std::uint8_t> pixels;  // RGB, row-major, top row first
  RgbImage() = default;
  RgbImage(int w, int h, std::uint8_t fill = 0) : width(w), height(h), pixels(static_cast<std::size_t>(w) * h * 3, fill) {}
  std::uint8_t* at(int x, int y) { return &pixels[(static_cast<std::size_t>(y) * width + x) * 3]; }
};

// Throws std::runtime_error naming the file on failure.
void write_png(const std::string& path, const RgbImage& image);
// Reads an 8-bit RGB or RGBA PNG (for tests); throws on anything else.
RgbImage read_png(const std::string& path);

}  // namespace hoplan::report

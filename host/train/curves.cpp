// Loss curves as a PNG: four panels (total, imitation, heatmap, occupancy), log-scale
// loss against step, train as a smoothed line (exponential moving average over ~1 % of
// the steps) over the raw steps in light grey, validation as dots per epoch.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>

#include "host/report/png.h"
#include "host/train/trainer.h"

namespace hoplan::train {

namespace {

struct Series {
  std::vector<double> step;
  std::vector<std::vector<double>> values;  // loss, imitation, heatmap, occupancy
};

Series read_csv(const std::string& path, const std::vector<std::string>& columns) {
  Series s;
  s.values.resize(columns.size());
  std::ifstream f(path);
  std::string line;
  if (!std::getline(f, line)) return s;
  std::vector<std::string> head;
  std::stringstream hs(line);
  for (std::string c; std::getline(hs, c, ',');) head.push_back(c);
  auto index = [&](const std::string& c) {
    auto it = std::find(head.begin(), head.end(), c);
    return it == head.end() ? -1 : static_cast<int>(it - head.begin());
  };
  const int step_col = index("step");
  std::vector<int> cols;
  for (const auto& c : columns) cols.push_back(index(c));
  while (std::getline(f, line)) {
    std::vector<std::string> cells;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) cells.push_back(c);
    if (step_col < 0 || static_cast<int>(cells.size()) <= step_col) continue;
    try {
      s.step.push_back(std::stod(cells[static_cast<std::size_t>(step_col)]));
      for (std::size_t k = 0; k < cols.size(); ++k)
        s.values[k].push_back(cols[k] >= 0 && cols[k] < static_cast<int>(cells.size()) ? std::stod(cells[static_cast<std::size_t>(cols[k])]) : NAN);
    } catch (const std::exception&) {
      s.step.resize(s.values[0].size());
    }
  }
  return s;
}

// A 3 x 5 pixel font for the labels (digits, a few letters, '.', '-', '+').
const std::map<char, const char*>& glyphs() {
  static const std::map<char, const char*> g = {
      {'0', "111101101101111"}, {'1', "010110010010111"}, {'2', "111001111100111"}, {'3', "111001111001111"},
      {'4', "101101111001001"}, {'5', "111100111001111"}, {'6', "111100111101111"}, {'7', "111001001001001"},
      {'8', "111101111101111"}, {'9', "111101111001111"}, {'.', "000000000000010"}, {'-', "000000111000000"},
      {'+', "000010111010000"}, {'e', "000111111100111"}, {'a', "000011101101011"}, {'c', "000111100100111"},
      {'h', "100100111101101"}, {'i', "010000010010010"}, {'l', "110010010010111"}, {'m', "000111111101101"},
      {'n', "000110101101101"}, {'o', "000111101101111"}, {'p', "000111101111100"}, {'r', "000111100100100"},
      {'s', "000111110011111"}, {'t', "010111010010011"}, {'u', "000101101101111"}, {'v', "000101101101010"},
      {'y', "000101111001111"}, {'k', "100101110101101"}, {'g', "000111101111001"}, {'d', "001111101101111"},
      {'(', "010100100100010"}, {')', "010001001001010"}, {'/', "001001010100100"}, {' ', "000000000000000"}};
  return g;
}

struct Canvas {
  report::RgbImage img;
  void put(int x, int y, std::array<std::uint8_t, 3> c) {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
    std::memcpy(img.at(x, y), c.data(), 3);
  }
  void line(double x0, double y0, double x1, double y1, std::array<std::uint8_t, 3> c) {
    const int n = static_cast<int>(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
    for (int i = 0; i <= n; ++i) {
      const double t = static_cast<double>(i) / n;
      put(static_cast<int>(std::lround(x0 + t * (x1 - x0))), static_cast<int>(std::lround(y0 + t * (y1 - y0))), c);
    }
  }
  void text(int x, int y, const std::string& s, std::array<std::uint8_t, 3> c, int scale = 2) {
    for (char ch : s) {
      auto it = glyphs().find(static_cast<char>(std::tolower(static_cast<unsigned char>(ch))));
      if (it != glyphs().end())
        for (int r = 0; r < 5; ++r)
          for (int q = 0; q < 3; ++q)
            if (it->second[r * 3 + q] == '1')
              for (int a = 0; a < scale; ++a)
                for (int b = 0; b < scale; ++b) put(x + q * scale + a, y + r * scale + b, c);
      x += 4 * scale;
    }
  }
};

std::string short_number(double v) {
  char buf[32];
  if (v >= 100 || v < 0.01) std::snprintf(buf, sizeof buf, "%.0e", v);
  else std::snprintf(buf, sizeof buf, "%.2g", v);
  return buf;
}

}  // namespace

void write_loss_curves(const std::string& train_csv, const std::string& val_csv, const std::string& png) {
  const std::vector<std::string> cols = {"loss", "imitation", "heatmap", "occupancy"};
  const Series train = read_csv(train_csv, cols), val = read_csv(val_csv, cols);
  const int pw = 480, ph = 300, W = 2 * pw, H = 2 * ph;
  Canvas cv{report::RgbImage(W, H, 255)};
  const double max_step = std::max(1.0, train.step.empty() ? 1.0 : train.step.back());
  for (std::size_t k = 0; k < cols.size(); ++k) {
    const int ox = static_cast<int>(k % 2) * pw, oy = static_cast<int>(k / 2) * ph;
    const int left = ox + 60, right = ox + pw - 15, top = oy + 30, bottom = oy + ph - 35;
    // Range over what is finite and positive.
    double lo = INFINITY, hi = 0;
    for (const Series* s : {&train, &val})
      for (double v : s->values[k])
        if (std::isfinite(v) && v > 0) lo = std::min(lo, v), hi = std::max(hi, v);
    cv.text(left, oy + 10, cols[k] + (k == 0 ? " (total)" : ""), {0, 0, 0});
    cv.line(left, bottom, right, bottom, {0, 0, 0});
    cv.line(left, top, left, bottom, {0, 0, 0});
    cv.text(right - 32, bottom + 8, "step", {90, 90, 90});
    cv.text(left, bottom + 8, "0", {90, 90, 90});
    cv.text((left + right) / 2 - 12, bottom + 8, short_number(max_step / 2), {90, 90, 90});
    cv.text(right - 100, bottom + 8, short_number(max_step), {90, 90, 90});
    if (!(hi > 0) || !std::isfinite(lo)) continue;
    double l0 = std::floor(std::log10(lo)), l1 = std::ceil(std::log10(hi));
    if (l1 <= l0) l1 = l0 + 1;
    auto X = [&](double step) { return left + (right - left) * step / max_step; };
    auto Y = [&](double v) { return bottom - (bottom - top) * (std::log10(v) - l0) / (l1 - l0); };
    for (double d = l0; d <= l1; d += 1) {
      cv.line(left - 4, Y(std::pow(10, d)), right, Y(std::pow(10, d)), {225, 225, 225});
      cv.text(ox + 4, static_cast<int>(Y(std::pow(10, d))) - 5, short_number(std::pow(10, d)), {90, 90, 90});
    }
    const auto& v = train.values[k];
    const double a = 1.0 / std::max(1.0, 0.01 * static_cast<double>(v.size()));
    double ema = NAN;
    double px = NAN, py = NAN;
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!(std::isfinite(v[i]) && v[i] > 0)) continue;
      cv.put(static_cast<int>(X(train.step[i])), static_cast<int>(Y(v[i])), {200, 200, 200});
    }
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (!(std::isfinite(v[i]) && v[i] > 0)) continue;
      ema = std::isnan(ema) ? v[i] : (1 - a) * ema + a * v[i];
      const double x = X(train.step[i]), y = Y(ema);
      if (!std::isnan(px)) cv.line(px, py, x, y, {30, 90, 200});
      px = x, py = y;
    }
    for (std::size_t i = 0; i < val.step.size(); ++i) {
      const double vv = val.values[k][i];
      if (!(std::isfinite(vv) && vv > 0)) continue;
      const int x = static_cast<int>(X(val.step[i])), y = static_cast<int>(Y(vv));
      for (int dx = -3; dx <= 3; ++dx)
        for (int dy = -3; dy <= 3; ++dy)
          if (dx * dx + dy * dy <= 9) cv.put(x + dx, y + dy, {220, 60, 30});
    }
    cv.text(right - 130, top, "train", {30, 90, 200});
    cv.text(right - 60, top, "val", {220, 60, 30});
  }
  report::write_png(png, cv.img);
}

}  // namespace hoplan::train

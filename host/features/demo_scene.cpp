#include "host/features/demo_scene.h"

#include <cmath>
#include <numbers>
#include <random>

#include "host/scene/vehicle.h"

namespace hoplan::features {
namespace {

using kernels::Vec2;

// Points along an arc (or a straight line when curvature is 0).
std::vector<Vec2> arc(Vec2 start, double heading, double curvature, double length, int n) {
  std::vector<Vec2> pts;
  for (int i = 0; i < n; ++i) {
    const double s = length * i / (n - 1);
    if (std::abs(curvature) < 1e-9) {
      pts.push_back({start.x + s * std::cos(heading), start.y + s * std::sin(heading)});
    } else {
      const double r = 1.0 / curvature;
      const double a = heading + s * curvature;
      pts.push_back({start.x + r * (std::sin(a) - std::sin(heading)), start.y - r * (std::cos(a) - std::cos(heading))});
    }
  }
  return pts;
}

// The strip of `width` around a centreline: left side forward, right side back.
std::vector<Vec2> strip(const std::vector<Vec2>& c, double width) {
  std::vector<Vec2> left, right;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Vec2 a = c[i == 0 ? 0 : i - 1];
    const Vec2 b = c[i + 1 < c.size() ? i + 1 : i];
    const double dx = b.x - a.x, dy = b.y - a.y, len = std::hypot(dx, dy);
    const Vec2 n{-dy / len * 0.5 * width, dx / len * 0.5 * width};
    left.push_back({c[i].x + n.x, c[i].y + n.y});
    right.push_back({c[i].x - n.x, c[i].y - n.y});
  }
  std::vector<Vec2> out = left;
  out.insert(out.end(), right.rbegin(), right.rend());
  return out;
}

std::vector<Vec2> rect(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

}  // namespace

kernels::RasterScene make_demo_scene() {
  kernels::RasterScene scene;
  constexpr double kLane = 3.5;
  constexpr double kCross = 25.0;  // intersection centre, metres ahead of the ego
  constexpr double kHalf = 2 * kLane;
  const double pi = std::numbers::pi;

  auto lane = [&](const std::vector<Vec2>& centre, bool on_route) {
    scene.polygons.push_back({strip(centre, kLane), kChannelRoad, 1.0f});
    scene.polylines.push_back({centre, 0.5, kChannelBaselines, 1.0f});
    if (on_route) scene.polygons.push_back({strip(centre, kLane), kChannelRoute, 1.0f});
  };
  // Main road along x: forward lanes at y = 0 and -3.5, oncoming at 3.5 and 7.
  for (double y : {0.0, -kLane, kLane, 2 * kLane}) {
    const bool forward = y <= 0.0;
    lane(arc({-70.0, y}, 0.0, 0.0, kCross - kHalf + 70.0, 2), forward && y == 0.0);
    lane(arc({kCross + kHalf, y}, 0.0, 0.0, 60.0, 2), false);
  }
  // Cross road along y through x = kCross.
  for (double x : {kCross - 1.5 * kLane, kCross - 0.5 * kLane, kCross + 0.5 * kLane, kCross + 1.5 * kLane}) {
    const bool route = x == kCross + 0.5 * kLane;  // the left turn ends here, heading +y
    lane(arc({x, kHalf + 1.75}, pi / 2, 0.0, 60.0, 2), route);
    lane(arc({x, -kHalf - 1.75 - 60.0}, pi / 2, 0.0, 60.0, 2), false);
  }
  // Intersection area and the turn connectors (baseline paths only).
  scene.polygons.push_back({rect(kCross - kHalf, -kHalf - 1.75, kCross + kHalf, kHalf + 1.75), kChannelRoad, 1.0f});
  const auto left_turn = arc({kCross - kHalf, 0.0}, 0.0, 1.0 / (kHalf + 0.5 * kLane), 0.5 * pi * (kHalf + 0.5 * kLane), 24);
  scene.polylines.push_back({left_turn, 0.5, kChannelBaselines, 1.0f});
  scene.polygons.push_back({strip(left_turn, kLane), kChannelRoute, 1.0f});
  scene.polylines.push_back({arc({kCross - kHalf, -kLane}, 0.0, -1.0 / (0.5 * kLane), 0.5 * pi * 0.5 * kLane, 12),
                             0.5, kChannelBaselines, 1.0f});
  scene.polylines.push_back({arc({kCross - kHalf, 0.0}, 0.0, 0.0, 2 * kHalf, 2), 0.5, kChannelBaselines, 1.0f});
  // Crosswalks (0.5) on all four arms and the stop line before the intersection.
  scene.polygons.push_back({rect(kCross - kHalf - 4.0, -kHalf, kCross - kHalf - 1.0, kHalf), kChannelRoad, 0.5f});
  scene.polygons.push_back({rect(kCross + kHalf + 1.0, -kHalf, kCross + kHalf + 4.0, kHalf), kChannelRoad, 0.5f});
  scene.polygons.push_back({rect(kCross - kHalf, kHalf + 2.0, kCross + kHalf, kHalf + 5.0), kChannelRoad, 0.5f});
  scene.polygons.push_back({rect(kCross - kHalf, -kHalf - 5.0, kCross + kHalf, -kHalf - 2.0), kChannelRoad, 0.5f});
  scene.polylines.push_back({{{kCross - kHalf - 4.5, -kLane - 1.75}, {kCross - kHalf - 4.5, 1.75}}, 0.5,
                             kChannelRoad, 0.5f});

  // Agents: (x, y, heading, speed); history at -1.0, -0.5, 0 s, older frames dimmer.
  struct Agent {
    double x, y, heading, speed, length, width;
  };
  const Agent agents[] = {{14.0, -kLane, 0.0, 7.0, 4.8, 2.0},          {-18.0, 0.0, 0.0, 8.0, 4.6, 1.9},
                          {40.0, kLane, pi, 9.0, 4.7, 2.0},             {kCross - 0.5 * kLane, 22.0, -pi / 2, 6.0, 4.5, 1.9},
                          {kCross + 1.5 * kLane, -30.0, pi / 2, 5.0, 12.0, 2.6}, {-40.0, -kLane, 0.0, 10.0, 4.9, 2.0},
                          {55.0, 2 * kLane, pi, 11.0, 4.6, 1.9}};
  for (const Agent& a : agents) {
    for (int h = 0; h < 3; ++h) {
      const double dt = -0.5 * (2 - h);
      const float dim = static_cast<float>(h + 1) / 3.0f;
      scene.boxes.push_back({{a.x + dt * a.speed * std::cos(a.heading), a.y + dt * a.speed * std::sin(a.heading)},
                             a.heading, a.length, a.width, kChannelAgents, dim});
    }
  }
  // Ego footprint about its rear axle at the origin, and its speed as a plane.
  const auto& v = scene::kPacifica;
  scene.boxes.push_back({{v.center_offset(), 0.0}, 0.0, v.length(), v.width, kChannelEgo, 1.0f});
  scene.boxes.push_back({{0.0, 0.0}, 0.0, 1000.0, 1000.0, kChannelSpeed, static_cast<float>(8.0 / kSpeedNormaliser)});
  return scene;
}

kernels::RasterScene make_benchmark_scene(std::uint32_t seed) {
  std::mt19937 rng(seed);
  auto uni = [&](double a, double b) { return std::uniform_real_distribution<double>(a, b)(rng); };
  kernels::RasterScene scene;
  const double pi = std::numbers::pi;
  for (int i = 0; i < 60; ++i) {
    const auto centre = arc({uni(-56, 56), uni(-56, 56)}, uni(-pi, pi), uni(-0.03, 0.03), uni(30, 80), 20);
    scene.polygons.push_back({strip(centre, 3.5), i % 3 == 0 ? kChannelRoute : kChannelRoad, 1.0f});  // 40 vertices
  }
  for (int i = 0; i < 60; ++i) {
    const auto pts = arc({uni(-56, 56), uni(-56, 56)}, uni(-pi, pi), uni(-0.05, 0.05), uni(20, 80), 20);
    scene.polylines.push_back({pts, 0.5, kChannelBaselines, 1.0f});
  }
  for (int i = 0; i < 40; ++i) {
    scene.boxes.push_back({{uni(-56, 56), uni(-56, 56)}, uni(-pi, pi), uni(4.0, 5.5), uni(1.8, 2.2), kChannelAgents,
                           static_cast<float>(uni(0.3, 1.0))});
  }
  return scene;
}

}  // namespace hoplan::features

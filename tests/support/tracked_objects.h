#pragma once
// A tracked object for planner tests: a 4.5 x 1.8 m car (or another type) at (x, y),
// heading `heading`, moving along it at `speed`.
#include <cmath>

#include "host/scene/scenario.h"

namespace hoplan::test {

inline scene::TrackedObject moving_car(double x, double y, double heading, double speed,
                                       scene::ObjectType type = scene::ObjectType::Vehicle) {
  scene::TrackedObject o;
  o.type = type;
  o.center = {x, y, heading};
  o.length = 4.5;
  o.width = 1.8;
  o.vx = speed * std::cos(heading);
  o.vy = speed * std::sin(heading);
  return o;
}

}  // namespace hoplan::test

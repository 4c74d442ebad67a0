#include "host/planners/lane_change_gap.h"

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <limits>

#include "host/scene/vehicle.h"

namespace hoplan::planners {

namespace {

struct LaneCoordinates {
  double arc, lateral, heading;
};

// Where p lies along the lane: its arc and signed offset (left +), and the lane's heading
// there. The ego's lane path starts where the ego's element starts, often a few metres
// behind it; a point behind that start is placed on the start's tangent, continued back.
LaneCoordinates lane_coordinates(const scene::Path& lane, double ego_arc, scene::Point p, double back) {
  const auto proj = lane.project_near(p, ego_arc, back, 20.0);
  if (proj.arc > 1e-6) return {proj.arc, proj.lateral, lane.heading(proj.arc)};
  const scene::Pose start = lane.pose(0.0);
  const scene::Point local = scene::to_local(start, p);
  return {std::min(local.x, 0.0), local.y, start.heading};
}

}  // namespace

double gap_time_at(const LaneChangeGapRule& rule, double ego_speed) {
  const double crossing = ego_speed > 0.0 ? rule.crossing_distance / ego_speed : std::numeric_limits<double>::infinity();
  return std::min(rule.gap_time, crossing + rule.gap_margin);
}

int lane_departure(const scene::Path& lane, double ego_arc, const scene::Pose& ego, const std::vector<solver::State>& knots, double dt,
                   const LaneChangeGapRule& rule) {
  if (lane.length() <= 0.0 || knots.size() < 2) return 0;
  // The farthest knot decides.
  double farthest = 0.0;
  for (std::size_t k = 1; k < knots.size() && dt * static_cast<double>(k) <= rule.knots_horizon + 1e-9; ++k) {
    const scene::Point g = scene::to_global(ego, scene::Point{knots[k].x, knots[k].y});
    const double lateral = lane.project_near(g, ego_arc, 5.0, 200.0).lateral;
    if (std::abs(lateral) > std::abs(farthest)) farthest = lateral;
  }
  if (std::abs(farthest) < rule.departure) return 0;
  const int side = farthest > 0.0 ? 1 : -1;
  const double now = lane.project_near(ego.point(), ego_arc, 5.0, 5.0).lateral;
  return side * (farthest - now) < rule.outward ? 0 : side;
}

std::optional<LaneChangeConflict> vehicle_in_the_way(const scene::Path& lane, double ego_arc, double ego_speed, int side,
                                                     std::span<const scene::TrackedObject> objects, const LaneChangeGapRule& rule) {
  if (side == 0) return std::nullopt;
  const double ego_rear = ego_arc - scene::kPacifica.rear_length, ego_front = ego_arc + scene::kPacifica.front_length;
  const double gap_time = gap_time_at(rule, std::max(0.0, ego_speed));
  std::optional<LaneChangeConflict> worst;
  double worst_time = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const scene::TrackedObject& o = objects[i];
    if (o.type != scene::ObjectType::Vehicle && o.type != scene::ObjectType::Bicycle) continue;
    auto [arc, lateral, lane_heading] = lane_coordinates(lane, ego_arc, o.center.point(), rule.look_behind + o.length);
    lateral *= side;
    if (lateral < rule.min_lateral || lateral > rule.max_lateral) continue;
    if (std::abs(scene::wrap_angle(o.center.heading - lane_heading)) > rule.max_heading) continue;
    const double front = arc + 0.5 * o.length, back = arc - 0.5 * o.length;
    if (back > ego_front) continue;  // ahead of the ego: the rules that look ahead see it
    const double gap = ego_rear - front;
    if (gap > rule.look_behind) continue;
    const double along = o.vx * std::cos(lane_heading) + o.vy * std::sin(lane_heading);
    const double closing = along - std::max(0.0, ego_speed);
    double time = std::numeric_limits<double>::infinity();
    if (gap < rule.min_gap) time = 0.0;                                             // alongside
    else if (closing > 0.0 && gap < closing * gap_time) time = gap / closing;  // closing in
    else if (gap < rule.near_behind) time = gap_time;                           // close behind
    if (time < worst_time) {
      worst_time = time;
      worst = LaneChangeConflict{i, side, gap, closing, gap < rule.min_gap};
    }
  }
  return worst;
}

std::optional<LaneChangeConflict> lane_change_conflict(const scene::Path& lane, double ego_arc, const scene::Pose& ego, double ego_speed,
                                                       const std::vector<solver::State>& knots, double dt,
                                                       std::span<const scene::TrackedObject> objects, const LaneChangeGapRule& rule) {
  return vehicle_in_the_way(lane, ego_arc, ego_speed, lane_departure(lane, ego_arc, ego, knots, dt, rule), objects, rule);
}

int straddled_side(const scene::Map& map, scene::MapId lane_id, const scene::Pose& ego) {
  const scene::Lane* own = map.lane(lane_id);
  if (own == nullptr) return 0;
  for (const scene::Point& corner : scene::footprint(ego)) {
    const scene::Lane* at = map.lane_at(corner);
    if (at == nullptr || at->id == own->id || at->roadblock_id != own->roadblock_id) continue;
    return at->lane_index < own->lane_index ? 1 : -1;  // a smaller index lies further left
  }
  return 0;
}

bool refusal_holds(const LaneRefusal& last, int side, std::int64_t now_us, const LaneChangeGapRule& rule) {
  if (side == 0 || last.side != side || now_us < last.time_us) return false;
  return 1e-6 * static_cast<double>(now_us - last.time_us) < rule.hold;
}

std::string describe(const LaneChangeConflict& c) {
  char text[160];
  if (c.alongside)
    std::snprintf(text, sizeof text, "a vehicle alongside in the lane to the %s", c.side > 0 ? "left" : "right");
  else
    std::snprintf(text, sizeof text, "a vehicle %.0f m behind in the lane to the %s, closing at %.1f m/s", c.gap, c.side > 0 ? "left" : "right",
                  c.closing);
  return text;
}

}  // namespace hoplan::planners

#include "host/synth/world.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "host/scene/vehicle.h"

namespace hoplan::synth {

using scene::MapId;
using scene::Point;
using scene::Pose;

// ---------------------------------------------------------------- lights
scene::LightStatus light_at(const WorldSpec& spec, MapId connector, double t) {
  for (const LightPhase& p : spec.phases)
    if (t >= p.t0 && t < p.t1 && std::find(p.green.begin(), p.green.end(), connector) != p.green.end())
      return scene::LightStatus::Green;
  return scene::LightStatus::Red;
}

// ---------------------------------------------------------------- simulation
namespace {

struct Driver {
  const VehicleSpec* spec;
  Path path;
  double s = 0.0, v = 0.0, a = 0.0;
  bool gone = false;
  double front = 0.0;  // reference point -> front bumper
  double center = 0.0;  // reference point -> geometric centre
  struct CrosswalkSpan {
    double a0, a1;                   // arc interval of the path inside it
    const scene::Polygon* polygon;  // the crosswalk
  };
  std::vector<CrosswalkSpan> crosswalks;
  std::vector<std::pair<double, MapId>> lights;       // (connector start arc, connector) with a traffic light
  struct StopSign {
    double arc = 0.0;                       // where the path enters the stop line
    const scene::Polygon* junction = nullptr;  // the intersection it guards
    double waited = 0.0;                    // seconds at standstill at the line
    bool served = false;
  };
  std::vector<StopSign> stop_signs;
  bool waiting_at_sign(double front_s) const {
    for (const auto& st : stop_signs)
      if (!st.served && st.arc - front_s < 2.0 && st.arc - front_s > -0.5) return true;
    return false;
  }
};

double smoothstep5(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
}

double lateral_at(const VehicleSpec& v, double t) {
  if (v.lane_change_start < 0.0) return v.initial_lateral;
  return v.initial_lateral * (1.0 - smoothstep5((t - v.lane_change_start) / v.lane_change_duration));
}

Point pedestrian_at(const PedestrianSpec& p, double t) {
  if (p.times.empty()) return {};
  if (t <= p.times.front()) return p.points.front();
  for (size_t i = 0; i + 1 < p.times.size(); ++i)
    if (t < p.times[i + 1]) {
      const double u = (t - p.times[i]) / (p.times[i + 1] - p.times[i]);
      return p.points[i] + u * (p.points[i + 1] - p.points[i]);
    }
  return p.points.back();
}

}  // namespace

SimulatedWorld simulate(const scene::Map& map, const WorldSpec& spec) {
  std::vector<Driver> drivers;
  int ego = -1;
  for (const VehicleSpec& v : spec.vehicles) {
    Driver d;
    d.spec = &v;
    try {
      d.path = Path(map, v.route);
    } catch (const std::exception& e) {
      throw std::invalid_argument("vehicle " + v.token + ": " + e.what());
    }
    d.s = v.s0, d.v = v.v0;
    if (v.is_ego) {
      if (ego >= 0) throw std::invalid_argument("world: more than one ego vehicle");
      ego = static_cast<int>(drivers.size());
      d.front = scene::kPacifica.front_length;
      d.center = scene::kPacifica.center_offset();
    } else {
      d.front = 0.5 * v.length;
    }
    // Crosswalk intervals and signalised connectors along the path.
    for (const scene::Area& cw : map.data().crosswalks) {
      double a0 = -1.0, a1 = -1.0;
      for (double s = 0.0; s < d.path.length(); s += 0.5)
        if (scene::contains(cw.polygon, d.path.pose(s).point())) {
          if (a0 < 0.0) a0 = s;
          a1 = s;
        }
      if (a0 >= 0.0) d.crosswalks.push_back({a0, a1, &cw.polygon});
    }
    for (size_t k = 0; k < d.path.elements().size(); ++k)
      if (const auto* c = map.lane_connector(d.path.elements()[k]); c && c->has_traffic_light())
        d.lights.push_back({d.path.element_start(k), c->id});
    for (const scene::StopLine& sl : map.data().stop_lines) {
      if (sl.type != scene::StopLineType::StopSign) continue;
      for (double s = 0.0; s < d.path.length(); s += 0.25)
        if (scene::contains(sl.polygon, d.path.pose(s).point())) {
          Driver::StopSign st;
          st.arc = s;
          for (const scene::Area& in : map.data().intersections)
            if (scene::distance_to_polygon(in.polygon, sl.polygon[0]) < 6.0) st.junction = &in.polygon;
          d.stop_signs.push_back(st);
          break;
        }
    }
    drivers.push_back(std::move(d));
  }
  if (ego < 0) throw std::invalid_argument("world: no ego vehicle");

  std::vector<scene::MapId> signalised;
  for (const auto& c : map.data().lane_connectors)
    if (c.has_traffic_light()) signalised.push_back(c.id);

  const int steps = static_cast<int>(std::lround(spec.duration_s / kLogDt));
  SimulatedWorld out;
  out.frames.reserve(static_cast<size_t>(steps));
  std::vector<double> accel(drivers.size());
  std::vector<Pose> pose(drivers.size());
  std::vector<std::array<Point, 4>> box(drivers.size());

  for (int k = 0; k < steps; ++k) {
    const double t = k * kLogDt;
    for (size_t i = 0; i < drivers.size(); ++i) {
      const Driver& d = drivers[i];
      pose[i] = d.path.pose(d.s, lateral_at(*d.spec, t));
      // Heading correction of a lane change: atan(dl/ds).
      const double dl = (lateral_at(*d.spec, t + 0.01) - lateral_at(*d.spec, t)) / 0.01;
      pose[i].heading = scene::wrap_angle(pose[i].heading + std::atan2(dl, std::max(d.v, 0.5)));
      const Point c = scene::to_global(pose[i], {d.center, 0.0});
      const double len = d.spec->is_ego ? scene::kPacifica.length() : d.spec->length;
      const double wid = d.spec->is_ego ? scene::kPacifica.width : d.spec->width;
      box[i] = scene::box_corners({c.x, c.y, pose[i].heading}, len, wid);
    }

    // ---- record the frame at time t
    scene::Frame f;
    f.timestamp_us = static_cast<std::int64_t>(k) * 50'000;
    for (size_t i = 0; i < drivers.size(); ++i) {
      const Driver& d = drivers[i];
      const double kap = d.path.curvature(d.s);
      if (d.spec->is_ego) {
        scene::EgoState& e = f.ego;
        e.timestamp_us = f.timestamp_us;
        e.rear_axle = pose[i];
        e.vx = d.v, e.vy = 0.0;
        e.ax = d.a, e.ay = d.v * d.v * kap;
        e.yaw_rate = d.v * kap;
        continue;
      }
      if (d.gone) continue;
      scene::TrackedObject o;
      o.track_token = d.spec->token;
      o.type = d.spec->type;
      const Point c = scene::to_global(pose[i], {d.center, 0.0});
      o.center = {c.x, c.y, pose[i].heading};
      o.length = d.spec->length, o.width = d.spec->width, o.height = d.spec->height;
      o.vx = d.v * std::cos(pose[i].heading), o.vy = d.v * std::sin(pose[i].heading);
      f.objects.push_back(std::move(o));
    }
    for (const PedestrianSpec& p : spec.pedestrians) {
      const Point q = pedestrian_at(p, t), q1 = pedestrian_at(p, t + 0.1);
      const Point vel = 10.0 * (q1 - q);
      scene::TrackedObject o;
      o.track_token = p.token;
      o.type = scene::ObjectType::Pedestrian;
      const double h = scene::norm(vel) > 0.05 ? std::atan2(vel.y, vel.x) : 0.0;
      o.center = {q.x, q.y, h};
      o.length = 0.7, o.width = 0.7, o.height = 1.75;
      o.vx = vel.x, o.vy = vel.y;
      f.objects.push_back(std::move(o));
    }
    for (const StaticSpec& s : spec.statics) {
      scene::TrackedObject o;
      o.track_token = s.token;
      o.type = s.type;
      o.center = s.pose;
      o.length = s.length, o.width = s.width, o.height = s.height;
      f.objects.push_back(std::move(o));
    }
    for (MapId c : signalised) f.lights.push_back({c, light_at(spec, c, t)});
    out.frames.push_back(std::move(f));

    // ---- accelerations
    for (size_t i = 0; i < drivers.size(); ++i) {
      Driver& d = drivers[i];
      if (d.gone) continue;
      const VehicleSpec& vs = *d.spec;
      const bool is_ego = vs.is_ego;
      const double a_max = is_ego ? 1.2 : 1.5, b_comf = is_ego ? 1.6 : 2.0;
      const double stop_decel = is_ego ? 1.0 : 1.5;
      const double lat_max = is_ego ? 2.3 : 2.8;
      const double my_lat = lateral_at(vs, t);
      const double my_width = is_ego ? scene::kPacifica.width : vs.width;
      const double front_s = d.s + d.front;
      // Desired speed: cruise, speed limits and curvature ahead (braking 1 m/s^2 to them).
      double v0 = vs.desired_speed;
      for (double ahead = 0.0; ahead <= 80.0 && d.s + ahead < d.path.length(); ahead += 2.0) {
        const double arc = d.s + ahead;
        double lim = vs.desired_speed;
        if (const auto* lane = map.lane(d.path.element_at(arc)); lane && lane->speed_limit) lim = std::min(lim, *lane->speed_limit);
        if (const auto* c = map.lane_connector(d.path.element_at(arc)); c && c->speed_limit) lim = std::min(lim, *c->speed_limit);
        lim = std::min(lim, std::sqrt(lat_max / std::max(std::abs(d.path.curvature(arc)), 1e-4)));
        v0 = std::min(v0, std::sqrt(lim * lim + 2.0 * 1.0 * ahead));
      }
      v0 = std::max(v0, 0.1);
      double a_cmd = a_max * (1.0 - std::pow(d.v / v0, 4));
      a_cmd = std::max(a_cmd, -2.0);

      // Stationary targets: distance from the front bumper to where it must stop.
      std::vector<double> stops;
      auto leader = [&](double gap, double v_lead) {
        if (v_lead < 0.5) {
          stops.push_back(gap - vs.min_gap);
          return;
        }
        const double s_star = vs.min_gap + std::max(0.0, d.v * vs.headway + d.v * (d.v - v_lead) / (2.0 * std::sqrt(a_max * b_comf)));
        const double a = a_max * (1.0 - std::pow(d.v / v0, 4) - std::pow(s_star / std::max(gap, 0.1), 2));
        a_cmd = std::min(a_cmd, a);
      };
      for (size_t j = 0; j < drivers.size(); ++j) {
        if (j == i || drivers[j].gone) continue;
        const Point c = scene::to_global(pose[j], {drivers[j].center, 0.0});
        if (scene::distance(c, pose[i].point()) > 90.0) continue;
        const auto pr = d.path.project_near(c, d.s, 5.0, 90.0);
        if (pr.arc <= d.s || pr.distance > 10.0) continue;
        const double other_w = drivers[j].spec->is_ego ? scene::kPacifica.width : drivers[j].spec->width;
        const double other_l = drivers[j].spec->is_ego ? scene::kPacifica.length() : drivers[j].spec->length;
        const bool in_corridor = std::abs(pr.lateral - my_lat) < 0.5 * (my_width + other_w) + 0.3 ||
                                 std::abs(pr.lateral) < 0.5 * (my_width + other_w) + 0.3;
        if (!in_corridor) continue;
        if (std::abs(scene::wrap_angle(pose[j].heading - d.path.heading(pr.arc))) > 1.0) continue;
        leader(pr.arc - front_s - 0.5 * other_l, drivers[j].v);
      }
      for (const StaticSpec& st : spec.statics) {
        if (scene::distance(st.pose.point(), pose[i].point()) > 90.0) continue;
        const auto pr = d.path.project_near(st.pose.point(), d.s, 5.0, 90.0);
        if (pr.arc <= d.s || std::abs(pr.lateral - my_lat) > 0.5 * (my_width + st.width) + 0.3) continue;
        stops.push_back(pr.arc - front_s - 0.5 * st.length - vs.min_gap);
      }
      // Pedestrians in (or, for the expert, about to step into) a crosswalk on the path,
      // or on the path itself.
      for (const PedestrianSpec& p : spec.pedestrians) {
        const double horizon = is_ego ? 3.0 : 0.0;
        for (double dt = 0.0; dt <= horizon + 1e-9; dt += 0.5) {
          const Point q = pedestrian_at(p, t + dt);
          const auto pr = d.path.project_near(q, d.s, 5.0, 60.0);
          if (pr.arc > d.s && std::abs(pr.lateral - my_lat) < 0.5 * my_width + 1.0) stops.push_back(pr.arc - front_s - 2.5);
          for (const auto& cw : d.crosswalks) {
            if (cw.a1 < front_s || cw.a0 > d.s + 60.0) continue;
            if (front_s > cw.a0 + 0.5) continue;  // already in it: clear it
            if (scene::contains(*cw.polygon, q)) stops.push_back(cw.a0 - front_s - 1.0);
          }
        }
      }
      // Red lights: stop the front bumper 4.5 m before the connector (behind the stop line).
      if (vs.obeys_lights)
        for (const auto& [start, conn] : d.lights) {
          const double gap = start - 4.5 - front_s;
          if (gap < -0.5 || gap > 100.0) continue;
          if (light_at(spec, conn, t) != scene::LightStatus::Red) continue;
          if (d.v * d.v / (2.0 * std::max(gap, 0.1)) > 3.5) continue;  // too late to stop: go
          stops.push_back(gap);
        }
      if (vs.stop_at && (!vs.stop_until_t || t < *vs.stop_until_t)) stops.push_back(*vs.stop_at - front_s);
      // Stop signs: come to a full stop at the line, wait 1.5 s, then go once no one on
      // the priority road will reach the junction within 4 s (or is in it).
      for (auto& st : d.stop_signs) {
        const double gap = st.arc - front_s;
        if (st.served || gap < -0.5 || gap > 80.0) continue;
        stops.push_back(gap);
        if (d.v < 0.05 && gap < 1.0) {
          st.waited += kLogDt;
          bool clear = true;
          for (size_t j = 0; j < drivers.size() && clear && st.junction; ++j) {
            if (j == i || drivers[j].gone) continue;
            const Point c = scene::to_global(pose[j], {drivers[j].center, 0.0});
            const double dist = scene::distance_to_polygon(*st.junction, c);
            if (dist < 3.0 + 4.0 * drivers[j].v && !drivers[j].waiting_at_sign(drivers[j].s + drivers[j].front)) clear = false;
          }
          if (st.waited >= 1.5 && clear) st.served = true;
        }
      }

      for (double gap : stops) {
        const double dist = gap - 0.3;
        if (dist > 150.0) continue;
        if (dist <= 0.05) {
          a_cmd = std::min(a_cmd, d.v > 0.05 ? -4.0 : -d.v / kLogDt);
          continue;
        }
        const double v_t = std::sqrt(2.0 * stop_decel * dist);
        a_cmd = std::min(a_cmd, d.v > v_t ? -d.v * d.v / (2.0 * dist) : std::min(a_cmd, (v_t - d.v) / 0.5));
      }
      // Comfort: jerk and acceleration limits (the expert's are inside nuPlan's bounds).
      const double jerk = is_ego ? 2.8 : 6.0;
      const double a_lo = is_ego ? -3.8 : -5.0, a_hi = is_ego ? 1.5 : 2.5;
      a_cmd = std::clamp(a_cmd, a_lo, a_hi);
      // Release the brake as the speed runs out (|a| <= sqrt(j v), half the jerk budget), so the stop itself
      // is inside the jerk limit instead of a step from -a to 0.
      if (is_ego && a_cmd < 0.0) a_cmd = std::max(a_cmd, -std::sqrt(jerk * d.v));  // margin for the lag
      a_cmd = std::clamp(a_cmd, d.a - jerk * kLogDt, d.a + jerk * kLogDt);
      accel[i] = a_cmd;
    }
    // ---- integrate
    for (size_t i = 0; i < drivers.size(); ++i) {
      Driver& d = drivers[i];
      if (d.gone) continue;
      double v1 = d.v + accel[i] * kLogDt;
      double a = accel[i];
      if (v1 <= 0.0) {
        v1 = 0.0;
        a = 0.0;  // at standstill the brake holds: no jerk carried over
      }
      d.s += 0.5 * (d.v + v1) * kLogDt;
      d.v = v1;
      d.a = a;
      if (d.s + d.front >= d.path.length() - 0.5) {
        if (d.spec->is_ego) throw std::invalid_argument("world: the ego reached the end of its route at t = " + std::to_string(t) + " s");
        d.gone = true;  // agents leave the map
      }
    }
  }
  return out;
}

}  // namespace hoplan::synth

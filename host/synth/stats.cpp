#include "host/synth/stats.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

namespace hoplan::synth {

TownStats measure_town(const Town& t) {
  TownStats s;
  s.location = t.map.location;
  s.extent_km2 = t.extent_km2, s.drivable_km2 = t.drivable_km2;
  for (const auto& l : t.map.lanes) s.lane_km += scene::polyline_length(l.baseline) * 1e-3;
  s.junctions = static_cast<int>(t.junctions.size());
  for (const auto& j : t.junctions) {
    s.t_junctions += j.roads.size() == 3;
    s.four_way += j.roads.size() >= 4;
    ++s.by_control[static_cast<size_t>(j.control)];
  }
  s.roads = static_cast<int>(t.roads.size());
  for (const auto& r : t.roads) {
    s.one_way += r.lanes_bwd == 0;
    s.max_lanes = std::max({s.max_lanes, r.lanes_fwd, r.lanes_bwd});
  }
  s.parking_slots = static_cast<int>(t.parking.size());
  s.pudo = static_cast<int>(t.map.pudo.size());
  s.crosswalks = static_cast<int>(t.map.crosswalks.size());
  return s;
}

LogStats measure_log(const std::vector<scene::Frame>& f, int tag, const std::string& type) {
  LogStats s;
  s.type = type;
  s.tag_s = tag * kLogDt;
  const int k0 = std::max(0, tag - 60), k1 = std::min(static_cast<int>(f.size()) - 1, tag + 240);
  s.calm = true, s.parked = true;
  double prev_a = 0.0;
  for (int k = k0; k <= k1; k += 2) {
    const scene::Frame& fr = f[static_cast<size_t>(k)];
    std::array<int, kClasses> c{};
    for (const auto& o : fr.objects) {
      const scene::Point q = scene::to_local(fr.ego.rear_axle, o.center.point());
      if (std::abs(q.x) >= 56.0 || std::abs(q.y) >= 56.0) continue;
      switch (o.type) {
        case scene::ObjectType::Vehicle: ++c[o.speed() > 0.5 ? kMovingVehicle : kStoppedVehicle]; break;
        case scene::ObjectType::Pedestrian: ++c[kPedestrian]; break;
        case scene::ObjectType::Bicycle: ++c[kBicycle]; break;
        default: ++c[kStaticObject]; break;
      }
    }
    s.in_view.push_back(c);
    const double a = fr.ego.ax;
    s.speed.push_back(fr.ego.speed());
    s.accel.push_back(a);
    if (k > k0) s.jerk.push_back((a - prev_a) / (2 * kLogDt));
    prev_a = a;
    s.lat_accel.push_back(fr.ego.ay);
    s.calm &= std::abs(a) <= 0.1;
    s.parked &= fr.ego.speed() <= 0.3;
  }
  return s;
}

namespace {

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1))];
}

}  // namespace

std::string format_stats(const std::vector<TownStats>& towns, const std::vector<LogStats>& logs) {
  std::ostringstream o;
  char buf[512];
  o << "towns\n";
  std::snprintf(buf, sizeof buf, "  %-24s %7s %7s %7s %5s %4s %4s %4s %4s %4s %4s %5s %5s %5s %4s %4s\n", "location", "km^2", "road", "lane km",
                "junc", "T", "4way", "sig", "aws", "mss", "unc", "roads", "1-way", "park", "pudo", "xwlk");
  o << buf;
  for (const auto& t : towns) {
    std::snprintf(buf, sizeof buf, "  %-24s %7.2f %7.3f %7.1f %5d %4d %4d %4d %4d %4d %4d %5d %5d %5d %4d %4d\n", t.location.c_str(), t.extent_km2,
                  t.drivable_km2, t.lane_km, t.junctions, t.t_junctions, t.four_way, t.by_control[0], t.by_control[1], t.by_control[2],
                  t.by_control[3], t.roads, t.one_way, t.parking_slots, t.pudo, t.crosswalks);
    o << buf;
  }
  if (logs.empty()) return o.str();
  // Agents in the raster per 10 Hz frame.
  static const char* names[kClasses] = {"moving vehicles", "stopped/parked vehicles", "pedestrians", "cyclists", "static objects"};
  o << "agents in the 112 m raster per frame (" << logs.size() << " windows): mean, median, p90; share of frames with none\n";
  for (int c = 0; c < kClasses; ++c) {
    std::vector<double> v;
    for (const auto& l : logs)
      for (const auto& f : l.in_view) v.push_back(f[static_cast<size_t>(c)]);
    double mean = 0.0, none = 0.0;
    for (double x : v) mean += x, none += x == 0.0;
    const double frames = static_cast<double>(std::max<size_t>(1, v.size()));
    mean /= frames;
    std::snprintf(buf, sizeof buf, "  %-24s %6.1f %5.0f %5.0f   %5.1f %%\n", names[c], mean, quantile(v, 0.5), quantile(v, 0.9),
                  100.0 * none / frames);
    o << buf;
  }
  auto dist = [&](const char* name, auto get, bool absolute) {
    std::vector<double> v;
    for (const auto& l : logs)
      for (double x : get(l)) v.push_back(absolute ? std::abs(x) : x);
    std::snprintf(buf, sizeof buf, "  %-28s p10 %6.2f  p50 %6.2f  p90 %6.2f  p99 %6.2f  max %6.2f\n", name, quantile(v, 0.1), quantile(v, 0.5),
                  quantile(v, 0.9), quantile(v, 0.99), quantile(v, 1.0));
    o << buf;
  };
  o << "expert over the windows (10 Hz)\n";
  dist("speed (m/s)", [](const LogStats& l) { return l.speed; }, false);
  dist("|longitudinal accel| (m/s^2)", [](const LogStats& l) { return l.accel; }, true);
  dist("|jerk| (m/s^3)", [](const LogStats& l) { return l.jerk; }, true);
  dist("|lateral accel| (m/s^2)", [](const LogStats& l) { return l.lat_accel; }, true);
  int calm = 0, parked = 0, contacts = 0, waited_for_gap = 0;
  SimulatedWorld::Decisions d;
  for (const auto& l : logs) {
    calm += l.calm, parked += l.parked, contacts += l.agent_contacts;
    const auto& x = l.decisions;
    waited_for_gap += x.lane_change_waits > 0;
    d.lane_changes += x.lane_changes, d.passes += x.passes, d.overtakes += x.overtakes, d.yields += x.yields, d.stop_signs += x.stop_signs;
    d.creeps += x.creeps, d.yellow_stops += x.yellow_stops, d.yellow_goes += x.yellow_goes, d.nudges += x.nudges;
    d.pedestrian_stops += x.pedestrian_stops;
  }
  std::snprintf(buf, sizeof buf,
                "  windows with |a| never above 0.1 m/s^2: %d of %zu; never moving: %d\n"
                "decisions of the expert over the 40 s logs (sums): lane changes %d (passing an obstruction or a slow vehicle %d, of them overtaking %d;\n"
                "  logs where it waited for a gap %d), yields %d, stop-sign stops %d (crept on %d), yellow: stopped %d / went %d, nudges %d, stops for pedestrians %d\n"
                "  agent-agent contact frames (20 Hz, all logs): %d\n",
                calm, logs.size(), parked, d.lane_changes, d.passes, d.overtakes, waited_for_gap, d.yields, d.stop_signs, d.creeps, d.yellow_stops, d.yellow_goes,
                d.nudges, d.pedestrian_stops, contacts);
  o << buf;
  // Where the tags fall, per type.
  std::map<std::string, std::vector<double>> tags;
  std::map<std::string, int> draws;
  for (const auto& l : logs) tags[l.type].push_back(l.tag_s), draws[l.type] += l.draws;
  o << "tag time (s) per type: min / median / max; draws per log\n";
  for (const auto& [t, v] : tags) {
    std::snprintf(buf, sizeof buf, "  %-56s %5.1f %5.1f %5.1f   %4.1f\n", t.c_str(), quantile(v, 0.0), quantile(v, 0.5), quantile(v, 1.0),
                  static_cast<double>(draws[t]) / static_cast<double>(v.size()));
    o << buf;
  }
  return o.str();
}

}  // namespace hoplan::synth

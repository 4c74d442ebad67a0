#pragma once
// The synthetic world's dynamics, stepped jointly at the log's 20 Hz:
// - vehicles and cyclists on lane paths, driven by IDM towards the nearest of their
//   leaders and stop targets (red and yellow lights, stop signs, pedestrians, yields),
//   each with its own driving style;
// - right of way at junctions: a connector yields to conflicting connectors of higher
//   rank (town.h) whose traffic reaches the conflict within the critical gap; stop signs
//   mean a full stop, a wait, then go (all-way stops first come, first served; minor
//   roads once the priority road is clear), creeping up to the junction edge when it
//   is not;
// - lane changes where a route holds two lanes of one roadblock in a row, started
//   only when the target lane has room ahead and behind (gap acceptance), otherwise
//   waited for, stopping at the lane's end if no gap comes;
// - nudging: the ego steers within its lane (and up to a lane line beyond it) around
//   static objects that stick into it, stopping behind those it cannot pass;
// - scripted pedestrians (walk, wait at a kerb, cross, or jaywalk), static objects, and
//   signal plans with yellow and all-red.
// The ego (the expert) sees pedestrians 3 s ahead and drives jerk-limited inside
// nuPlan's comfort bounds at or below the limit.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/path.h"
#include "host/scene/scenario.h"
#include "host/synth/town.h"

namespace hoplan::synth {

using scene::Path;

// How one driver drives.
struct DrivingStyle {
  double headway = 1.2;      // IDM time gap, s
  double min_gap = 2.0;      // standstill gap, bumper to bumper
  double accel = 1.2;        // IDM maximum acceleration
  double decel = 1.8;        // comfortable braking
  double critical_gap = 4.0; // seconds of clear conflicting traffic it needs to go
};

struct VehicleSpec {
  std::string token;  // track token (16 hex characters); names the vehicle in messages
  bool is_ego = false;
  scene::ObjectType type = scene::ObjectType::Vehicle;
  double length = 4.8, width = 2.0, height = 1.6;
  // Lanes and connectors; two lanes of one roadblock in a row are a lane change between them.
  std::vector<scene::MapId> route;
  double s0 = 0.0, v0 = 0.0;    // initial arc (of the reference point) on the first segment, speed
  double desired_speed = 10.0;  // cruise speed (capped by limits and curvature)
  DrivingStyle style;
  double lane_change_after = 0.0;  // earliest time (s) a lane change may start
  bool lane_change_passes = false;  // the (first) lane change goes around an obstruction or a slow vehicle (made once near it)
  std::optional<double> stop_at;       // stop the front bumper at this arc length (first segment)
  std::optional<double> stop_until_t;  // ... and hold until this time (then go)
  bool obeys_lights = true;
};

struct PedestrianSpec {
  std::string token;
  // Piecewise-linear walk: times (s) and positions, held before the first and after the last.
  std::vector<double> times;
  std::vector<scene::Point> points;
  // When set, the walk's clock starts only once the ego's rear axle comes within this
  // distance of the first point (someone who steps out as the car comes up).
  std::optional<double> start_when_ego_within;
};

struct StaticSpec {
  std::string token;
  scene::ObjectType type = scene::ObjectType::Vehicle;
  scene::Pose pose;  // centre
  double length = 4.6, width = 1.9, height = 1.5;
};

struct LightInterval {
  double t0 = 0.0, t1 = 0.0;
  scene::LightStatus status = scene::LightStatus::Red;
};

struct WorldSpec {
  std::vector<VehicleSpec> vehicles;  // exactly one has is_ego
  std::vector<PedestrianSpec> pedestrians;
  std::vector<StaticSpec> statics;
  // Signal timing per lane connector; a signalised connector is red outside its intervals.
  std::unordered_map<scene::MapId, std::vector<LightInterval>> lights;
  double duration_s = 40.0;
};

struct SimulatedWorld {
  std::vector<scene::Frame> frames;  // 20 Hz, timestamps in µs from 0; frame tokens empty
  // What the expert decided, counted over the log.
  struct Decisions {
    int lane_changes = 0, lane_change_waits = 0;  // changes made; steps it waited for a gap
    int passes = 0;                               // of the changes, those around an obstruction or a slow vehicle
    int overtakes = 0;                            // ... of those, the ones made behind a slower vehicle
    int yields = 0;                               // times it held at a junction for traffic with right of way
    int stop_signs = 0, creeps = 0;               // full stops made; stops it crept on from
    int yellow_stops = 0, yellow_goes = 0;        // yellow: stopped for it, or too close and went
    int nudges = 0;                               // obstacles it steered around
    int pedestrian_stops = 0;                     // stops held for a pedestrian
  } expert;
  int agent_contacts = 0;  // frames where two agents' boxes overlap (not the ego)
};

inline constexpr double kLogDt = 0.05;  // nuPlan's lidar_pc rate
// The log holds what the ego's sensors would see: objects whose centre, and signalised
// connectors whose start, lie within this range of its rear axle (the world beyond is
// simulated all the same).
inline constexpr double kSensorRange = 100.0;

// Nudging past a static object: a driver leans at most kNudgeOverLine over its lane line;
// the expert also keeps its rear axle kExpertCentreInside inside its own lane (nuPlan
// scores a centre in the oncoming lane as driving against traffic; 0.5 m leaves room for the
// tracking controller that replays the log, 0.3 m did not) and kExpertPassClearance from
// the object (0.8 m: the replaying tracker lags a nudge by up to ~0.3 m and nuPlan's
// time-to-collision projects the ego's heading 1 s on; at 0.6 m the replayed expert
// failed it beside cars in the pick-up zones).
inline constexpr double kNudgeOverLine = 1.1, kExpertCentreInside = 0.5, kExpertPassClearance = 0.8;
// The largest lateral offset from the lane's middle a nudge may take.
double nudge_room(double lane_width, double width, bool is_ego);
// How far into a lane (from its kerb edge) an obstruction may stick: at least enough that
// a car keeping to the lane's middle hits it (0.1 m more than the room beside it), at most
// what the expert passes by a nudge with kExpertPassClearance and 0.1 m to spare.
double least_blocking_protrusion(double lane_width);
double most_passable_protrusion(double lane_width);

// Steps the world; throws std::invalid_argument naming the vehicle if a route is broken.
// `give_up`, when given, is asked after every simulated second with the frames so far;
// when it answers true the simulation stops there (the caller has seen enough to reject it).
using GiveUp = std::function<bool(const std::vector<scene::Frame>& frames)>;
SimulatedWorld simulate(const Town& town, const scene::Map& map, const WorldSpec& spec, const GiveUp& give_up = {});

scene::LightStatus light_at(const WorldSpec& spec, scene::MapId connector, double t);

// The highest speed at arc s0 of a route from which the curves and limits ahead can be
// met braking at 0.8 m/s^2 (the start speed a planned vehicle may have).
double safe_start_speed(const scene::Map& map, const std::vector<scene::MapId>& route, double s0, double v, bool is_ego);

// A fixed-time plan for a signalised junction from `offset` s: each group green for its
// share of the cycle, then kYellowS of yellow and kAllRedS of all-red; written over [0, duration).
inline constexpr double kYellowS = 3.0, kAllRedS = 1.5;
void add_signal_plan(WorldSpec& spec, const JunctionInfo& junction, double offset, std::vector<double> green_s, double duration);

}  // namespace hoplan::synth

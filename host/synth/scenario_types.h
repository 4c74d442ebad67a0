#pragma once
// The 14 Val14 scenario types in a procedural town: for each, a place in the town where
// the type's situation can arise (a junction and turn, a bend, a pick-up area, a wide
// road...), an ego sent there from a start some seconds away, a town full of traffic
// around it, and the trigger itself as a predicate on a log's frames. Where the trigger
// first holds decides the tag, so it falls at varied times and places.
//
// The reference gives the triggers only in words (nuPlan's tagger is not public);
// hoplan reads them as follows, all on the 20 Hz log at frame k (ego = rear axle):
//   lead vehicle: the nearest vehicle ahead with |lateral| < 1.5 m in the ego frame;
//     gap = bumper to bumper along the ego heading.
//   "start of" a manoeuvre: the condition holds at k and did not 0.5 s earlier.
//   distances between vehicles: box to box (smallest distance of the oriented boxes).
//   starting_left/right_turn: rear axle inside a left (right) turning lane connector
//     (heading change > 0.6 rad), speed > 0.3 m/s, started.
//   starting_straight_traffic_light_intersection_traversal: inside a straight,
//     signalised lane connector, speed > 0.3 m/s, started.
//   stopping_with_lead: accel < -0.6 m/s^2, speed < 0.3 m/s, lead gap < 6 m.
//   high_lateral_acceleration: 1.5 < |a_lat| < 3 m/s^2, |yaw rate| > 0.1 rad/s,
//     outside intersections and lane connectors.
//   high_magnitude_speed: speed > 9 m/s, |accel| < 0.5 m/s^2.
//   low_magnitude_speed: 0.3 < speed < 1.2 m/s, |accel| < 0.5 m/s^2.
//   traversing_pickup_dropoff: ego centre inside a pick-up/drop-off area, speed > 0.3.
//   waiting_for_pedestrian_to_cross: speed < 0.3, a pedestrian inside a crosswalk,
//     ahead of the ego, within 8 m of the ego box.
//   behind_long_vehicle: lead vehicle longer than 8 m, gap 3..10 m, |lateral| < 0.5 m.
//   stationary_in_traffic: speed < 0.1, more than 6 vehicles within 8 m.
//   near_multiple_vehicles: speed > 6, more than 6 moving (> 0.5 m/s) vehicles within 8 m.
//   changing_lane: started moving sideways (> 0.15 m/s off its lane's baseline) and
//     within 6 s in the adjacent lane of the same roadblock.
//   following_lane_with_lead: speed > 3.5, lead speed > 3.5, lead gap < 7.5 m,
//     |lateral| < 1.0 m.
#include <random>
#include <string>
#include <vector>

#include "host/scene/map.h"
#include "host/scene/scenario.h"
#include "host/synth/town.h"
#include "host/synth/world.h"

namespace hoplan::synth {

// Deterministic 16-hex-character tokens from a 64-bit stream.
class TokenSource {
 public:
  explicit TokenSource(std::uint64_t seed) : state_(seed) {}
  std::string next();

 private:
  std::uint64_t state_;
};

struct ScenarioPlan {
  std::string type;
  WorldSpec world;
  std::vector<scene::MapId> route_roadblocks;  // the ego route's roadblocks and connectors
};

// How busy the town around the ego is.
struct TrafficParams {
  double density = 1.0;             // vehicles: about one per 24 m of lane at 1.0
  double cyclists = 0.06;           // share of kerb-lane vehicles that are bicycles
  double lane_changers = 0.15;      // share of vehicles on multi-lane roads that change lanes on the way
  double long_vehicles = 0.05;      // share of buses and trucks
  double slow_drivers = 0.1;        // share of cars driven at 45-65 % of the limit (trucks and buses at 60-80 %)
  double parking_occupancy = 0.6;   // kerbside slots taken
  double pedestrians = 14.0;        // walkers near the ego (crossers are half as many again)
  int jaywalkers = 2;
  int obstacles = 2;                // double-parked cars and work zones tried on kerb lanes nearby
  double obstructions = 8.0;        // ... and per km of the ego route's kerb lanes ahead
};

ScenarioPlan plan_scenario(const Town& town, const scene::Map& map, const std::string& type, std::mt19937_64& rng,
                           TokenSource& tokens, const TrafficParams& traffic = {});

// Whether the type's trigger holds at frame k of a 20 Hz log (frames before k and after
// it are used for the "started" and lane-change conditions: at most kTriggerLookahead
// frames after k are read, so a log cut beyond k + kTriggerLookahead gives the same answer).
inline constexpr int kTriggerLookahead = 120;
bool trigger_holds(const std::string& type, const scene::Map& map, const std::vector<scene::Frame>& frames, int k);

}  // namespace hoplan::synth

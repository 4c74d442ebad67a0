#pragma once
// Procedural synthetic towns in nuPlan's map layers, deterministic from a town seed.
//
// A town is a road graph grown from a jittered, rotated grid: nodes are moved off the
// lattice, a share of the edges is dropped (never disconnecting the graph), a few
// diagonals are added, so junctions are 4-way and T-shaped at varied angles and
// degree-2 nodes become bends. Every road gets its own cross-section (1-3 lanes per
// direction or one-way with 1-3 lanes, some with a kerbside parking strip), a speed limit
// and a curved centreline (bulges and rounded bends of many radii). Junctions are
// signalised, all-way stop, minor-road stop or uncontrolled. Lanes that fan out or merge
// at a junction give splits and merges; every inbound lane has at least one way on.
// Around that: crosswalks at controlled approaches and mid-block, sidewalks along every
// road, pick-up/drop-off areas on the kerb lane, car parks.
//
// Geometry is built around a local origin and moved to UTM at the end: everything a
// Town holds is in UTM metres.
#include <cstdint>
#include <map>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "host/scene/map.h"

namespace hoplan::synth {

enum class Turn : int { Straight = 0, Left = 1, Right = 2 };
enum class Control : int { Signal = 0, AllWayStop = 1, MinorStop = 2, Uncontrolled = 3 };

// Size and mix of a town; the defaults give about 1.2 km^2 with 25-40 junctions.
struct TownParams {
  int nodes_x = 7, nodes_y = 6;
  double spacing_min = 150.0, spacing_max = 210.0;  // between grid lines
  double jitter = 22.0;                             // node displacement (m)
  double drop_edges = 0.18;                         // share of lattice edges removed
  double one_way_share = 0.12;
  double signal_share = 0.45, all_way_stop_share = 0.2, minor_stop_share = 0.2;  // rest uncontrolled
};

struct RoadInfo {
  scene::Polyline ref;  // centreline; forward lanes on its right, backward on its left
  int lanes_fwd = 0, lanes_bwd = 0;
  double speed_limit = 11.176;
  bool major = false;           // priority road at minor-stop and uncontrolled junctions
  bool parking_fwd = false, parking_bwd = false;  // kerbside parking strip on that side
  int junction_start = -1, junction_end = -1;     // index into Town::junctions, -1: the town's edge
  scene::MapId roadblock_fwd = 0, roadblock_bwd = 0;
  std::vector<scene::MapId> lanes_fwd_ids, lanes_bwd_ids;  // left to right (lane_index order)
};

struct ConnectorInfo {
  int junction = -1;
  Turn turn = Turn::Straight;
  int from_road = -1, to_road = -1;
  // Right of way: a connector yields to every conflicting connector of higher rank
  // (priority road > minor road; straight and right > left).
  int rank = 0;
  std::vector<scene::MapId> conflicts;  // connectors of the same junction whose polygons cross it
};

struct JunctionInfo {
  scene::MapId intersection = 0;
  scene::Point center;
  Control control = Control::Uncontrolled;
  std::vector<int> roads;  // incident roads
  // Signal groups: the connectors released together (opposite approaches, then the
  // crossing pair; at some signals the lefts of each pair in a protected group first).
  std::vector<std::vector<scene::MapId>> signal_groups;
};

// A kerbside parking slot (centre pose) beside the road's outer lane.
struct ParkingSlot {
  scene::Pose pose;
};

struct Town {
  std::uint64_t seed = 0;
  scene::MapData map;
  double lane_width = 3.6;
  scene::Point origin_utm;  // local (0, 0) in UTM metres
  scene::MapId id_base = 0;  // added to every map id (slot * kTownSlotIds)
  std::vector<RoadInfo> roads;
  std::vector<JunctionInfo> junctions;
  std::unordered_map<scene::MapId, ConnectorInfo> connectors;
  std::map<std::pair<scene::MapId, scene::MapId>, scene::MapId> lane_connector;  // (from lane, to lane)
  std::vector<ParkingSlot> parking;
  // The right-of-way record of a lane connector (null for an id that is none).
  const ConnectorInfo* connector(scene::MapId id) const {
    const auto it = connectors.find(id);
    return it == connectors.end() ? nullptr : &it->second;
  }
  double drivable_km2 = 0.0, extent_km2 = 0.0;  // road area; bounding box of the network
};

// The town of a seed. `slot` places it in a map that several towns share (nuplan-devkit
// knows four map locations, so a suite's towns lie side by side in one): slot k moves it
// kTownSlotSpacing metres per step on a grid ten slots wide and its ids by k kTownSlotIds;
// slot 0 is the town as it lies alone.
inline constexpr int kTownSlots = 100;
inline constexpr double kTownSlotSpacing = 10000.0;
inline constexpr scene::MapId kTownSlotIds = 10'000'000;
Town make_town(std::uint64_t seed, const TownParams& params = {}, int slot = 0);

// A road's cross-section, the one place for it: how far the paved road reaches left and
// right of its centreline (lanes, then the gutter or the parking strip), and the offset
// that centres a one-way road's lanes on it.
double road_extent_left(const RoadInfo& road, double lane_width);
double road_extent_right(const RoadInfo& road, double lane_width);
double one_way_shift(const RoadInfo& road, double lane_width);

// Nothing stands at the kerb on a bend: no parking slot, obstruction or pick-up car where
// the road turns faster than this (1/200 m) within a few metres. A replaying tracker cuts
// a bend's inside by up to ~1 m (measured on judge10, 2026-12-24), and so does a driver.
inline constexpr double kNoParkingCurvature = 0.005;
// The mean absolute curvature of a polyline between arcs s0 and s1 (clamped to it): its
// heading's change over the distance.
double bend_curvature(const scene::Polyline& line, double s0, double s1);

// Each town is its own map location (nuPlan keys maps by location), version 1.0.
inline std::string town_location(std::uint64_t seed) { return "hoplan-synth-town-" + std::to_string(seed); }
inline constexpr const char* kTownVersion = "1.0";

}  // namespace hoplan::synth

#pragma once
// The synthetic town: a procedural nuPlan-style map, deterministic from a seed.
//
// A signalised four-way intersection at the origin of the local frame: a main road
// (3 lanes each way) west-east and a cross road (2 lanes each way) south-north. Up the
// north arm an unsignalised four-way intersection crosses a minor road (one lane each
// way) that has stop signs; the cross road goes through with priority. The
// east arm runs straight, then curves left by 90 degrees (radius from the seed) and goes
// north, for the high-lateral-acceleration scenarios. The west arm holds a mid-block
// crosswalk with pedestrian stop lines and a pick-up/drop-off area over its right
// lane; a car park lies beside it. Every approach has a traffic-light stop line and a
// crosswalk; left, straight and right lane connectors join the arms. Sidewalks
// (walkways) line the roads. The map is written in nuPlan's layers and ids.
#include <array>
#include <cstdint>
#include <map>
#include <utility>

#include "host/scene/map.h"

namespace hoplan::synth {

enum class Arm : int { West = 0, East = 1, South = 2, North = 3 };
enum class Turn : int { Straight = 0, Left = 1, Right = 2 };

struct ArmInfo {
  scene::MapId inbound_roadblock = 0, outbound_roadblock = 0;
  std::vector<scene::MapId> inbound_lanes, outbound_lanes;  // left to right (lane_index order)
  scene::MapId stop_line = 0;                               // traffic-light stop line of the inbound approach
};

struct Town {
  scene::MapData map;
  double lane_width = 3.6;
  double curve_radius = 60.0;
  double main_speed_limit = 13.4112;   // 30 mph
  double cross_speed_limit = 11.176;   // 25 mph
  std::array<ArmInfo, 4> arms;
  // (from lane, to lane) -> lane connector.
  std::map<std::pair<scene::MapId, scene::MapId>, scene::MapId> lane_connector;
  std::map<scene::MapId, Turn> connector_turn;
  std::map<scene::MapId, Arm> connector_from_arm;
  scene::MapId midblock_crosswalk = 0;  // on the west arm
  double midblock_crosswalk_x = -90.0;  // local x of its centre line
  scene::MapId pudo = 0;
  double pudo_x0 = -210.0, pudo_x1 = -150.0;
  scene::MapId carpark = 0;
  scene::Point origin_utm;  // local (0, 0) in UTM metres
  double half_x = 0.0, half_y = 0.0;  // intersection half extents (local)
  double west_length = 260.0, east_straight = 110.0;
  // The unsignalised intersection (id 7002) north of the signalised one (7001).
  double north_gap = 120.0;             // length of the cross road between them
  double north_intersection_y = 0.0;    // its centre (local)
  std::vector<scene::MapId> stop_signs;  // STOP_SIGN stop lines of the minor approaches
  ArmInfo minor_west, minor_east;       // minor road arms (inbound = towards the intersection)
  ArmInfo north_beyond;                 // the cross road north of it (outbound = northbound)
};

// Builds the town; map objects in UTM (local + origin_utm).
Town make_town(std::uint64_t seed);

// The location and version the town is written under.
inline constexpr const char* kTownLocation = "hoplan-synth-town";

}  // namespace hoplan::synth

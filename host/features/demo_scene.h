#pragma once
// Built-in scenes for the raster: a demo intersection drawn with the channel
// conventions of docs/conventions.md, and the benchmark scene of the raster issue.
#include <cstdint>

#include "host/features/channels.h"
#include "kernels/raster.h"

namespace hoplan::features {


// A four-way intersection in the ego frame: the ego 25 m before it, two lanes each way
// on both roads, crosswalks, a stop line, turn connectors, a left-turn route, agents
// with 1 s of history (older frames dimmer), ego speed 8 m/s.
kernels::RasterScene make_demo_scene();

// The benchmark scene: 60 lane polygons of 40 vertices, 60 polylines of 20 points,
// 40 oriented boxes, spread over the 112 m x 112 m default grid. Deterministic per seed.
kernels::RasterScene make_benchmark_scene(std::uint32_t seed);

}  // namespace hoplan::features

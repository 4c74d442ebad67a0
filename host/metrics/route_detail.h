#pragma once
// Map-object helpers shared by the metric implementations.
#include "host/metrics/metrics.h"

namespace hoplan::metrics::detail {

const scene::Polygon& polygon(const scene::Map& m, const RouteObject& o);
const scene::Polyline& baseline(const scene::Map& m, const RouteObject& o);
bool contains(const scene::Map& m, const RouteObject& o, scene::Point p);
RouteObjects outgoing(const scene::Map& m, const RouteObject& o);
RouteObjects incoming(const scene::Map& m, const RouteObject& o);
scene::MapId roadblock_of(const scene::Map& m, const RouteObject& o);
RouteObjects current_route_objects(const scene::Map& m, scene::Point p);
bool has(const RouteObjects& v, const RouteObject& o);

}  // namespace hoplan::metrics::detail

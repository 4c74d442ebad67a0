// scene::Map's spatial index: what a query returns does not depend on how an object is
// indexed, and a map with far-flung coordinates is indexed in bounded work.
#include <gtest/gtest.h>

#include <algorithm>

#include "host/scene/map.h"

namespace hoplan::scene {
namespace {

Lane square_lane(MapId id, double x0, double y0, double side) {
  Lane l;
  l.id = id;
  l.roadblock_id = 100 + id;
  l.polygon = {{x0, y0}, {x0 + side, y0}, {x0 + side, y0 + side}, {x0, y0 + side}};
  l.baseline = {{x0, y0 + 0.5 * side}, {x0 + side, y0 + 0.5 * side}};
  return l;
}

std::vector<MapId> ids(const Map& map, const std::vector<MapObjectRef>& refs) {
  std::vector<MapId> out;
  for (const auto& r : refs) out.push_back(map.id_of(r));
  std::sort(out.begin(), out.end());
  return out;
}

// fuzz_map_gpkg's slow inputs (tests/fuzz/corpus/map_gpkg/regression-slow-far-flung-*.gpkg)
// are maps whose coordinates span thousands of kilometres: the grid (at most 4 M cells)
// listed each object with a box that large in millions of cells (12-14 s to build under
// ASan). Objects that wide are kept in a list every query checks; queries answer as before.
TEST(Map, FarFlungObjectsAreIndexedInBoundedWorkAndStillFound) {
  MapData m;
  for (int i = 0; i < 20; ++i) m.lanes.push_back(square_lane(i + 1, 10.0 * i, 0.0, 5.0));  // a row of small lanes
  Lane huge = square_lane(50, -1.0e6, -1.0e6, 2.0e6);  // 2,000 km square: every cell
  m.lanes.push_back(huge);
  Lane strip = square_lane(51, 0.0, 0.0, 1.0);  // a 2 m strip at 45 degrees, 1,400 km long
  strip.polygon = {{300.0, 0.0}, {1.0e6 + 300.0, 1.0e6}, {1.0e6 + 300.0, 1.0e6 + 2.0}, {300.0, 2.0}};
  strip.baseline = {{300.0, 1.0}, {1.0e6 + 300.0, 1.0e6 + 1.0}};
  m.lanes.push_back(strip);
  const Map map(std::move(m));
  EXPECT_EQ(map.wide_objects(), 2u);
  EXPECT_LE(map.indexed_cell_entries(), 20u * 4u);  // each small lane in at most 4 cells
  // Box queries by bounding box, point queries by polygon, as for any object.
  EXPECT_EQ(ids(map, map.objects_in_box({-1.0, -1.0, 3.0, 1.5}, Layer::Lane)), (std::vector<MapId>{1, 50}));
  EXPECT_EQ(ids(map, map.objects_in_box({149.0, 4.0, 153.0, 4.5}, Layer::Lane)), (std::vector<MapId>{16, 50}));
  EXPECT_EQ(ids(map, map.objects_in_box({5.0e5, 5.0e5, 5.0e5 + 1.0, 5.0e5 + 1.0}, Layer::Lane)), (std::vector<MapId>{50, 51}));
  EXPECT_EQ(ids(map, map.objects_at({12.0, 2.0}, Layer::Lane)), (std::vector<MapId>{2, 50}));
  EXPECT_EQ(ids(map, map.objects_at({5.0e5 + 300.0, 5.0e5 + 1.0}, Layer::Lane)), (std::vector<MapId>{50, 51}));
  EXPECT_EQ(ids(map, map.objects_at({5.0e5 + 300.0, 10.0}, Layer::Lane)), std::vector<MapId>{50});  // in the strip's box only
  EXPECT_EQ(ids(map, map.objects_near({151.0, 4.0}, 0.5, Layer::Lane)), (std::vector<MapId>{16, 50}));
}

TEST(Map, AnOrdinaryMapHasNoWideObjects) {
  MapData m;
  for (int i = 0; i < 50; ++i) m.lanes.push_back(square_lane(i + 1, 30.0 * (i % 10), 30.0 * (i / 10), 20.0));
  const Map map(std::move(m));
  EXPECT_EQ(map.wide_objects(), 0u);
  EXPECT_EQ(ids(map, map.objects_at({35.0, 5.0}, Layer::Lane)), std::vector<MapId>{2});
}

}  // namespace
}  // namespace hoplan::scene

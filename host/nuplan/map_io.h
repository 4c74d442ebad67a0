#pragma once
// nuPlan maps on disk: `<maps_root>/nuplan-maps-v1.0.json` names each location's
// version; `<maps_root>/<location>/<version>/map.gpkg` holds the vector layers in
// WGS84, reprojected here to the UTM CRS the `meta` layer names (as the devkit does
// with geopandas' to_crs), through PROJ. Implemented in projection.cpp, map_read.cpp and
// map_write.cpp; the GeoPackage geometry codec is gpkg_geometry.h.
#include <string>

#include "host/scene/map.h"

namespace hoplan::nuplan {

// The map version nuplan-maps-v1.0.json gives for `location`; throws naming the file.
std::string map_version(const std::string& maps_root, const std::string& location);
std::string map_path(const std::string& maps_root, const std::string& location);

// Reads a map.gpkg: every layer of the reference the scene model holds.
scene::MapData read_map_gpkg(const std::string& gpkg_path);
scene::MapData read_map(const std::string& maps_root, const std::string& location);

// Writes a map.gpkg with nuPlan's layer and column names, geometry in WGS84, and
// records location/version in `meta`. Deterministic: the same data give the same bytes.
void write_map_gpkg(const std::string& gpkg_path, const scene::MapData& map);

// lon/lat (degrees) <-> UTM metres for an EPSG code, through PROJ (thread-safe: one
// PROJ context per call site).
class UtmTransform {
 public:
  explicit UtmTransform(int utm_epsg);
  UtmTransform(const UtmTransform&) = delete;
  ~UtmTransform();
  void to_utm(double* lon_x, double* lat_y, size_t n) const;
  void to_lonlat(double* x_lon, double* y_lat, size_t n) const;

 private:
  void* ctx_ = nullptr;
  void* pj_ = nullptr;
};

}  // namespace hoplan::nuplan

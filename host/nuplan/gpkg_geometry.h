#pragma once
// The GeoPackage geometry codec: a GeoPackage binary header ('GP', flags, SRS, envelope)
// followed by a WKB geometry (ISO and EWKB Z/M flavours read, 2-D little-endian written).
// Shared by the map reader and writer; errors are DataError naming `where`.
#include <string>
#include <vector>

#include "host/scene/geometry.h"

namespace hoplan::nuplan::gpkg {

struct Geometry {
  std::vector<std::vector<scene::Point>> rings;  // points: one ring of 1; lines: one ring; polygons: outer (+holes)
};

// Decodes a GeoPackage geometry blob; an empty geometry gives no rings.
Geometry parse_blob(const std::vector<unsigned char>& blob, const std::string& where);

// Encodes points as a GeoPackage blob in EPSG:4326 with an xy envelope.
// kind: 1 point, 2 line, 3 polygon (the ring closed here). Coordinates already lon/lat.
std::vector<unsigned char> make_blob(int kind, const std::vector<scene::Point>& pts);

}  // namespace hoplan::nuplan::gpkg

// lon/lat <-> UTM through PROJ (map_io.h).
#include <proj.h>

#include <string>

#include "host/nuplan/map_io.h"
#include "host/nuplan/sqlite.h"

namespace hoplan::nuplan {

UtmTransform::UtmTransform(int epsg) {
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* raw = proj_create_crs_to_crs(ctx, "EPSG:4326", ("EPSG:" + std::to_string(epsg)).c_str(), nullptr);
  if (!raw) {
    proj_context_destroy(ctx);
    throw DataError("PROJ: no transformation from EPSG:4326 to EPSG:" + std::to_string(epsg));
  }
  // EPSG:4326 is lat/lon by the book; normalise so coordinates go in as lon, lat.
  PJ* norm = proj_normalize_for_visualization(ctx, raw);
  proj_destroy(raw);
  if (!norm) {
    proj_context_destroy(ctx);
    throw DataError("PROJ: cannot normalise axis order for EPSG:" + std::to_string(epsg));
  }
  ctx_ = ctx;
  pj_ = norm;
}

UtmTransform::~UtmTransform() {
  proj_destroy(static_cast<PJ*>(pj_));
  proj_context_destroy(static_cast<PJ_CONTEXT*>(ctx_));
}

void UtmTransform::to_utm(double* x, double* y, size_t n) const {
  proj_trans_generic(static_cast<PJ*>(pj_), PJ_FWD, x, sizeof(double), n, y, sizeof(double), n, nullptr, 0, 0,
                     nullptr, 0, 0);
}
void UtmTransform::to_lonlat(double* x, double* y, size_t n) const {
  proj_trans_generic(static_cast<PJ*>(pj_), PJ_INV, x, sizeof(double), n, y, sizeof(double), n, nullptr, 0, 0,
                     nullptr, 0, 0);
}

}  // namespace hoplan::nuplan

// libFuzzer target: a nuPlan GeoPackage map: read (layers, geometry blobs, reprojection)
// and built into the map the planners query.
#include <exception>

#include "host/nuplan/map_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const hoplan::scene::Map map(hoplan::nuplan::read_map_gpkg(hoplan::fuzz::input_file(data, size, ".gpkg")));
  } catch (const std::exception&) {
  }
  return 0;
}

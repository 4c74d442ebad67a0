#pragma once
// The raster channels: one place for their indices and the speed normaliser.
namespace hoplan::features {

// Raster channels (docs/conventions.md).
enum RasterChannel : int {
  kChannelEgo = 0,
  kChannelAgents = 1,
  kChannelRoad = 2,
  kChannelBaselines = 3,
  kChannelRoute = 4,
  kChannelSpeed = 5,
  kRasterChannels = 6,
};
inline constexpr double kSpeedNormaliser = 30.0;  // m/s mapped to 1.0 in the speed channel

}  // namespace hoplan::features

#pragma once
// The training cache (docs/training.md): frames sampled from a nuPlan-layout dataset's
// scenarios, each stored as what is needed to rasterize it again (features::TrainingFrame)
// in one SQLite file:
//   meta(key TEXT PRIMARY KEY, value TEXT)   format, source, options, counts
//   frames(id INTEGER PRIMARY KEY, split TEXT ('train' / 'val'), log_name, scenario_token,
//          scenario_type, iteration INTEGER, data BLOB)
// `data` is a zlib-compressed little-endian record (see encode_frame). Logs are split
// into train and val as a whole, so no log is in both.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "host/features/training_sample.h"

namespace hoplan::train {

inline constexpr int kCacheFormat = 1;

class CacheError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct CacheOptions {
  std::string dataset;        // nuPlan-layout root (data/ + maps/)
  std::string out;            // the cache file
  int per_type = 50000;       // at most this many frames per scenario type
  int every = 5;              // sample every K-th iteration of a scenario (10 Hz)
  double val_fraction = 0.1;  // of the logs
  std::uint64_t seed = 0;
  int threads = 0;  // 0: all cores
  bool overwrite = false;
  std::function<void(int done, int total)> progress;
};

struct CacheSummary {
  int scenarios = 0, logs = 0, val_logs = 0;
  std::int64_t train_frames = 0, val_frames = 0, bytes = 0;
  double seconds = 0;
};

// Builds the cache atomically (a temporary file renamed at the end). Throws CacheError
// naming the dataset, log or scenario on bad input.
CacheSummary build_cache(const CacheOptions& options);

// Serialization of one frame (exposed for tests): encode -> decode is exact up to the
// float32 the record stores.
std::vector<unsigned char> encode_frame(const features::TrainingFrame& f);
features::TrainingFrame decode_frame(const unsigned char* data, std::size_t size, const std::string& where);

struct FrameInfo {
  std::int64_t id = 0;
  std::string log_name, scenario_token, scenario_type;
  int iteration = 0;
};

// Read access for the loader: the frame ids of a split in id order, then frames by id.
// One Cache per thread (SQLite handles are not shared).
class Cache {
 public:
  explicit Cache(const std::string& path);
  ~Cache();
  Cache(const Cache&) = delete;
  const std::string& path() const { return path_; }
  std::vector<FrameInfo> frames(const std::string& split) const;
  features::TrainingFrame read(std::int64_t id) const;
  std::string meta(const std::string& key) const;  // empty when absent

 private:
  struct Impl;
  std::string path_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hoplan::train

#include "host/train/cache.h"

#include <zlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/nuplan/sqlite.h"

namespace hoplan::train {

namespace fs = std::filesystem;
using features::TrainingFrame;

namespace {

constexpr std::uint32_t kRecordMagic = 0x31465448;  // "HTF1"

class Writer {
 public:
  void u32(std::uint32_t v) { put(&v, 4); }
  void i32(std::int32_t v) { put(&v, 4); }
  void f32(double v) {
    const float f = static_cast<float>(v);
    put(&f, 4);
  }
  std::vector<unsigned char> bytes;

 private:
  void put(const void* p, std::size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    bytes.insert(bytes.end(), c, c + n);
  }
};

class Reader {
 public:
  Reader(const unsigned char* p, std::size_t n, const std::string& where) : p_(p), n_(n), where_(where) {}
  std::uint32_t u32() { return get<std::uint32_t>(); }
  std::int32_t i32() { return get<std::int32_t>(); }
  double f32() {
    const float f = get<float>();
    if (!std::isfinite(f)) fail("a non-finite number");
    return f;
  }
  // A count of items of `item_bytes` each that must fit in what is left.
  std::uint32_t count(std::size_t item_bytes) {
    const std::uint32_t c = u32();
    if (static_cast<std::size_t>(c) > (n_ - at_) / std::max<std::size_t>(item_bytes, 1)) fail("a count beyond the record");
    return c;
  }
  bool done() const { return at_ == n_; }
  [[noreturn]] void fail(const std::string& what) const {
    throw CacheError(where_ + ": corrupt frame record (" + what + " at byte " + std::to_string(at_) + ")");
  }

 private:
  template <typename T>
  T get() {
    if (n_ - at_ < sizeof(T)) fail("truncated");
    T v;
    std::memcpy(&v, p_ + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  const unsigned char* p_;
  std::size_t n_, at_ = 0;
  std::string where_;
};

}  // namespace

std::vector<unsigned char> encode_frame(const TrainingFrame& f) {
  Writer w;
  w.u32(kRecordMagic);
  w.f32(f.speed);
  w.u32(static_cast<std::uint32_t>(f.expert.size()));
  for (const auto& p : f.expert) {
    w.f32(p.x);
    w.f32(p.y);
    w.f32(p.heading);
  }
  w.u32(static_cast<std::uint32_t>(f.scene.polygons.size()));
  for (const auto& p : f.scene.polygons) {
    w.i32(p.channel);
    w.f32(p.value);
    w.u32(static_cast<std::uint32_t>(p.points.size()));
    for (const auto& v : p.points) {
      w.f32(v.x);
      w.f32(v.y);
    }
  }
  w.u32(static_cast<std::uint32_t>(f.scene.polylines.size()));
  for (const auto& l : f.scene.polylines) {
    w.i32(l.channel);
    w.f32(l.value);
    w.f32(l.width);
    w.u32(static_cast<std::uint32_t>(l.points.size()));
    for (const auto& v : l.points) {
      w.f32(v.x);
      w.f32(v.y);
    }
  }
  w.u32(static_cast<std::uint32_t>(f.scene.boxes.size()));
  for (const auto& b : f.scene.boxes) {
    w.i32(b.channel);
    w.f32(b.value);
    for (double v : {b.center.x, b.center.y, b.heading, b.length, b.width}) w.f32(v);
  }
  w.u32(static_cast<std::uint32_t>(f.agents.size()));
  for (const auto& step : f.agents) {
    w.u32(static_cast<std::uint32_t>(step.size()));
    for (const auto& b : step)
      for (float v : {b.x, b.y, b.heading, b.length, b.width}) w.f32(v);
  }
  // zlib: a 4-byte raw size, then the deflate stream.
  uLongf packed = compressBound(static_cast<uLong>(w.bytes.size()));
  std::vector<unsigned char> out(4 + packed);
  const auto raw = static_cast<std::uint32_t>(w.bytes.size());
  std::memcpy(out.data(), &raw, 4);
  if (compress2(out.data() + 4, &packed, w.bytes.data(), static_cast<uLong>(w.bytes.size()), 6) != Z_OK)
    throw CacheError("training cache: zlib failed to compress a frame");
  out.resize(4 + packed);
  return out;
}

TrainingFrame decode_frame(const unsigned char* data, std::size_t size, const std::string& where) {
  if (size < 4) throw CacheError(where + ": corrupt frame record (shorter than its header)");
  std::uint32_t raw_size;
  std::memcpy(&raw_size, data, 4);
  if (raw_size > (64u << 20)) throw CacheError(where + ": corrupt frame record (claims " + std::to_string(raw_size) + " bytes)");
  std::vector<unsigned char> raw(raw_size);
  uLongf got = raw_size;
  if (uncompress(raw.data(), &got, data + 4, static_cast<uLong>(size - 4)) != Z_OK || got != raw_size)
    throw CacheError(where + ": corrupt frame record (the zlib stream does not inflate to its stated size)");
  Reader r(raw.data(), raw.size(), where);
  if (r.u32() != kRecordMagic) r.fail("not a hoplan frame record");
  TrainingFrame f;
  f.speed = static_cast<float>(r.f32());
  for (std::uint32_t n = r.count(12), i = 0; i < n; ++i) {
    const double x = r.f32(), y = r.f32(), h = r.f32();
    f.expert.push_back({x, y, h});
  }
  auto channel = [&](int limit) {
    const int c = r.i32();
    if (c < 0 || c >= limit) r.fail("a channel out of range");
    return c;
  };
  for (std::uint32_t n = r.count(12), i = 0; i < n; ++i) {
    kernels::RasterPolygon p;
    p.channel = channel(features::kRasterChannels);
    p.value = static_cast<float>(r.f32());
    for (std::uint32_t m = r.count(8), k = 0; k < m; ++k) {
      const double x = r.f32(), y = r.f32();
      p.points.push_back({x, y});
    }
    f.scene.polygons.push_back(std::move(p));
  }
  for (std::uint32_t n = r.count(16), i = 0; i < n; ++i) {
    kernels::RasterPolyline l;
    l.channel = channel(features::kRasterChannels);
    l.value = static_cast<float>(r.f32());
    l.width = r.f32();
    for (std::uint32_t m = r.count(8), k = 0; k < m; ++k) {
      const double x = r.f32(), y = r.f32();
      l.points.push_back({x, y});
    }
    f.scene.polylines.push_back(std::move(l));
  }
  for (std::uint32_t n = r.count(28), i = 0; i < n; ++i) {
    kernels::RasterBox b;
    b.channel = channel(features::kRasterChannels);
    b.value = static_cast<float>(r.f32());
    b.center.x = r.f32();
    b.center.y = r.f32();
    b.heading = r.f32();
    b.length = r.f32();
    b.width = r.f32();
    f.scene.boxes.push_back(b);
  }
  for (std::uint32_t n = r.count(4), i = 0; i < n; ++i) {
    std::vector<features::AgentBox> step;
    for (std::uint32_t m = r.count(20), k = 0; k < m; ++k) {
      features::AgentBox b;
      b.x = static_cast<float>(r.f32());
      b.y = static_cast<float>(r.f32());
      b.heading = static_cast<float>(r.f32());
      b.length = static_cast<float>(r.f32());
      b.width = static_cast<float>(r.f32());
      step.push_back(b);
    }
    f.agents.push_back(std::move(step));
  }
  if (!r.done()) r.fail("trailing bytes");
  if (f.expert.size() != static_cast<std::size_t>(features::kTargetSteps) || f.agents.size() != f.expert.size())
    r.fail("expected " + std::to_string(features::kTargetSteps) + " future steps");
  return f;
}

namespace {

struct Candidate {
  std::size_t ref = 0;
  int iteration = 0;
};

}  // namespace

CacheSummary build_cache(const CacheOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  if (o.per_type < 1) throw CacheError("cache: --per-type must be at least 1");
  if (o.every < 1) throw CacheError("cache: --every must be at least 1");
  if (!(o.val_fraction >= 0.0 && o.val_fraction < 1.0)) throw CacheError("cache: the val fraction must lie in [0, 1)");
  if (fs::exists(o.out) && !o.overwrite) throw CacheError("cache: " + o.out + " exists (--overwrite replaces it)");
  nuplan::Dataset d;
  try {
    d = nuplan::open_dataset(o.dataset);
  } catch (const std::exception& e) {
    throw CacheError(std::string("cache: ") + e.what());
  }
  nuplan::ScenarioFilter filter;
  filter.remove_invalid_goals = false;  // training frames need no goal
  const std::vector<nuplan::ScenarioRef> refs = nuplan::find_scenarios(d, filter);
  if (refs.empty()) throw CacheError("cache: " + o.dataset + " holds no tagged scenarios");

  // Split by log.
  std::vector<std::string> logs;
  for (const auto& r : refs) logs.push_back(r.log_name);
  std::sort(logs.begin(), logs.end());
  logs.erase(std::unique(logs.begin(), logs.end()), logs.end());
  std::mt19937_64 rng(o.seed);
  std::vector<std::string> shuffled = logs;
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  std::size_t n_val = static_cast<std::size_t>(std::llround(o.val_fraction * static_cast<double>(logs.size())));
  if (o.val_fraction > 0 && n_val == 0 && logs.size() >= 2) n_val = 1;
  const std::set<std::string> val_logs(shuffled.begin(), shuffled.begin() + static_cast<std::ptrdiff_t>(n_val));

  // Candidates per type (a scenario's 15 s window at 10 Hz), capped, in a seeded order.
  const int iterations = static_cast<int>(std::lround(nuplan::kScenarioDurationS * 10.0)) + 1;
  std::map<std::string, std::vector<Candidate>> by_type;
  for (std::size_t i = 0; i < refs.size(); ++i)
    for (int k = 0; k < iterations; k += o.every) by_type[refs[i].type].push_back({i, k});
  std::map<std::size_t, std::vector<int>> chosen;  // ref -> iterations
  for (auto& [type, cands] : by_type) {
    std::shuffle(cands.begin(), cands.end(), rng);
    if (cands.size() > static_cast<std::size_t>(o.per_type)) cands.resize(static_cast<std::size_t>(o.per_type));
    for (const Candidate& c : cands) chosen[c.ref].push_back(c.iteration);
  }
  // Ids fixed ahead, so the file is the same whatever order threads finish in.
  struct Job {
    std::size_t ref;
    std::vector<int> iterations;
    std::int64_t first_id;
  };
  std::vector<Job> jobs;
  std::int64_t next_id = 1;
  for (auto& [ref, its] : chosen) {
    std::sort(its.begin(), its.end());
    jobs.push_back({ref, its, next_id});
    next_id += static_cast<std::int64_t>(its.size());
  }

  const std::string tmp = o.out + ".partial";
  fs::remove(tmp);
  if (const fs::path parent = fs::path(o.out).parent_path(); !parent.empty()) fs::create_directories(parent);
  CacheSummary sum;
  {
    nuplan::Database db(tmp, nuplan::Database::Mode::Create);
    db.exec("PRAGMA journal_mode=OFF; PRAGMA synchronous=OFF;");
    db.exec("CREATE TABLE meta(key TEXT PRIMARY KEY, value TEXT);"
            "CREATE TABLE frames(id INTEGER PRIMARY KEY, split TEXT NOT NULL, log_name TEXT NOT NULL, scenario_token TEXT NOT NULL,"
            " scenario_type TEXT NOT NULL, iteration INTEGER NOT NULL, data BLOB NOT NULL);");
    db.exec("BEGIN");
    auto insert = db.prepare("INSERT INTO frames VALUES (?, ?, ?, ?, ?, ?, ?)");
    std::mutex db_mu, map_mu;
    std::map<std::string, std::shared_ptr<const scene::Map>> maps;
    std::set<std::pair<std::string, std::string>> seen;  // (log, lidar_pc token): overlapping scenarios
    std::atomic<std::size_t> next{0};
    std::atomic<int> done{0};
    std::string error;
    auto worker = [&] {
      for (std::size_t k; (k = next++) < jobs.size();) {
        const Job& job = jobs[k];
        const nuplan::ScenarioRef& ref = refs[job.ref];
        try {
          const nuplan::LogReader log(ref.db_path);
          const scene::Scenario s = nuplan::load_scenario(log, ref);
          std::shared_ptr<const scene::Map> map;
          {
            std::lock_guard lock(map_mu);
            auto& m = maps[s.map_location];
            if (!m) m = std::make_shared<const scene::Map>(nuplan::read_map(d.maps_root, s.map_location));
            map = m;
          }
          const std::string split = val_logs.count(ref.log_name) ? "val" : "train";
          std::int64_t id = job.first_id;
          for (int it : job.iterations) {
            const std::int64_t my_id = id++;
            if (!features::has_training_future(s, it)) continue;  // the log ends within 8 s
            TrainingFrame f = features::make_training_frame(*map, s, it);
            const std::vector<unsigned char> blob = encode_frame(f);
            std::lock_guard lock(db_mu);
            if (!seen.insert({ref.log_name, s.frames[static_cast<std::size_t>(it)].token}).second) continue;
            insert.reset();
            insert.bind(1, my_id).bind(2, split).bind(3, s.log_name).bind(4, s.token).bind(5, s.type);
            insert.bind(6, static_cast<std::int64_t>(it)).bind_blob(7, blob.data(), static_cast<int>(blob.size()));
            insert.step();
            (split == "val" ? sum.val_frames : sum.train_frames) += 1;
            sum.bytes += static_cast<std::int64_t>(blob.size());
          }
        } catch (const std::exception& e) {
          std::lock_guard lock(db_mu);
          if (error.empty()) error = ref.db_path + " (scenario " + ref.token + "): " + e.what();
          next = jobs.size();  // stop the others: nothing half-written is kept
        }
        const int n = ++done;
        if (o.progress) {
          std::lock_guard lock(db_mu);
          o.progress(n, static_cast<int>(jobs.size()));
        }
      }
    };
    const int threads = o.threads > 0 ? o.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    std::vector<std::thread> pool;
    for (int i = 0; i < std::min<int>(threads, static_cast<int>(jobs.size())); ++i) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
    if (!error.empty()) {
      db.exec("ROLLBACK");
      fs::remove(tmp);
      throw CacheError("cache: " + error);
    }
    sum.scenarios = static_cast<int>(jobs.size());
    sum.logs = static_cast<int>(logs.size());
    sum.val_logs = static_cast<int>(val_logs.size());
    auto meta = db.prepare("INSERT INTO meta VALUES (?, ?)");
    const std::vector<std::pair<std::string, std::string>> kv = {
        {"format", std::to_string(kCacheFormat)},
        {"dataset", fs::absolute(o.dataset).string()},
        {"per_type", std::to_string(o.per_type)},
        {"every", std::to_string(o.every)},
        {"val_fraction", std::to_string(o.val_fraction)},
        {"seed", std::to_string(o.seed)},
        {"scenarios", std::to_string(sum.scenarios)},
        {"logs", std::to_string(sum.logs)},
        {"val_logs", std::to_string(sum.val_logs)},
        {"train_frames", std::to_string(sum.train_frames)},
        {"val_frames", std::to_string(sum.val_frames)},
        {"stored_view", "304 x 304 px at 0.5 m/px around the ego"}};
    for (const auto& [k, v] : kv) {
      meta.reset();
      meta.bind(1, k).bind(2, v);
      meta.step();
    }
    db.exec("COMMIT");
  }
  fs::rename(tmp, o.out);
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

struct Cache::Impl {
  explicit Impl(const std::string& path) : db(path, nuplan::Database::Mode::ReadOnly) {}
  nuplan::Database db;
};

Cache::Cache(const std::string& path) : path_(path) {
  if (!fs::is_regular_file(path)) throw CacheError(path + ": no such training cache");
  try {
    impl_ = std::make_unique<Impl>(path);
    impl_->db.require_columns("frames", {"id", "split", "log_name", "scenario_token", "scenario_type", "iteration", "data"});
    impl_->db.require_columns("meta", {"key", "value"});
  } catch (const nuplan::DataError& e) {
    throw CacheError(path + ": not a hoplan training cache (" + e.what() + ")");
  }
  const std::string format = meta("format");
  if (format != std::to_string(kCacheFormat))
    throw CacheError(path + ": training cache format '" + format + "', this hoplan reads " + std::to_string(kCacheFormat));
}

Cache::~Cache() = default;

std::string Cache::meta(const std::string& key) const {
  auto st = impl_->db.prepare("SELECT value FROM meta WHERE key = ?");
  st.bind(1, key);
  return st.step() ? st.text(0) : std::string();
}

std::vector<FrameInfo> Cache::frames(const std::string& split) const {
  auto st = impl_->db.prepare("SELECT id, log_name, scenario_token, scenario_type, iteration FROM frames WHERE split = ? ORDER BY id");
  st.bind(1, split);
  std::vector<FrameInfo> out;
  while (st.step()) out.push_back({st.int64(0), st.text(1), st.text(2), st.text(3), static_cast<int>(st.int64(4))});
  return out;
}

features::TrainingFrame Cache::read(std::int64_t id) const {
  auto st = impl_->db.prepare("SELECT data, log_name, scenario_token, scenario_type, iteration FROM frames WHERE id = ?");
  st.bind(1, id);
  const std::string where = path_ + " frame " + std::to_string(id);
  if (!st.step()) throw CacheError(where + ": no such frame");
  const std::vector<unsigned char> blob = st.blob(0);
  TrainingFrame f = decode_frame(blob.data(), blob.size(), where);
  f.log_name = st.text(1);
  f.scenario_token = st.text(2);
  f.scenario_type = st.text(3);
  f.iteration = static_cast<int>(st.int64(4));
  return f;
}

}  // namespace hoplan::train

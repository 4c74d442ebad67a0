// The nearest-neighbour copy: its descriptor pools as stated, a frame of the index finds
// itself, and on that frame the planner drives exactly the expert's future from the
// ego's pose. Bad options are one clear message.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/planners/nn_copy.h"
#include "host/planners/registry.h"
#include "host/train/cache.h"
#include "tests/support/log_history.h"

namespace hoplan::planners {
namespace {

namespace fs = std::filesystem;
const std::string kMini = HOPLAN_FIXTURES "/nuplan-mini";

TEST(NnDescriptor, PoolsChannelsOneToFourAndIgnoresTheEgoAndSpeedPlanes) {
  const int rows = 16, cols = 24;  // 2 x 3 cells
  std::vector<float> raster(static_cast<std::size_t>(6 * rows * cols), 0.0f);
  auto at = [&](int c, int y, int x) -> float& { return raster[static_cast<std::size_t>((c * rows + y) * cols + x)]; };
  for (int y = 0; y < rows; ++y)
    for (int x = 0; x < cols; ++x) at(0, y, x) = 1.0f, at(5, y, x) = 0.5f;  // constant planes: not in it
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x) at(1, y, x) = 1.0f;  // channel 1, cell (0, 0) full
  at(4, 15, 23) = 0.64f;                              // channel 4, cell (1, 2): one pixel
  const std::vector<float> d = nn_descriptor(raster.data(), rows, cols);
  ASSERT_EQ(d.size(), 4u * 2u * 3u);
  for (std::size_t i = 0; i < d.size(); ++i) {
    const float want = i == 0 ? 1.0f : (i == 3 * 6 + 5 ? 0.01f : 0.0f);
    EXPECT_NEAR(d[i], want, 1e-7) << "value " << i;
  }
  EXPECT_THROW(nn_descriptor(raster.data(), 12, cols), std::invalid_argument);
}

TEST(NnCopyOptions, NeedTheCacheAndRefuseWhatTheyDoNotKnow) {
  EXPECT_THROW(nn_copy_config({}), std::invalid_argument);
  EXPECT_THROW(nn_copy_config({"cache=a.cache", "stride=0"}), std::invalid_argument);
  EXPECT_THROW(nn_copy_config({"cache=a.cache", "stride=2x"}), std::invalid_argument);
  EXPECT_THROW(nn_copy_config({"cache=a.cache", "heatmap=3"}), std::invalid_argument);
  EXPECT_THROW(nn_copy_config({"cache"}), std::invalid_argument);
  const NnCopyConfig c = nn_copy_config({"cache=a.cache", "stride=3"});
  EXPECT_EQ(c.cache, "a.cache");
  EXPECT_EQ(c.stride, 3);
  sim::PlannerSettings s;
  s.options = {"cache=/nonexistent/train.cache"};
  EXPECT_ANY_THROW(make_planner("nn_copy", s));
}

using test::LogHistory;

class NnCopyOnMini : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("hoplan-nn-copy-test-" + std::to_string(::getpid()));
    fs::create_directories(root_);
    train::CacheOptions c;
    c.dataset = kMini;
    c.out = cache();
    c.every = 40;
    c.val_fraction = 0.0;
    c.threads = 2;
    train::build_cache(c);
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string cache() { return (root_ / "mini.cache").string(); }
  static inline fs::path root_;
};

TEST_F(NnCopyOnMini, AnIndexedFrameIsItsOwnNearestAndThePlannerDrivesItsExpert) {
  const auto index = NnIndex::shared(cache());
  ASSERT_GT(index->size(), 5u);
  EXPECT_EQ(index.get(), NnIndex::shared(cache()).get()) << "one index per cache for the process";

  const nuplan::Dataset d = nuplan::open_dataset(kMini);
  sim::PlannerSettings settings;
  settings.options = {"cache=" + cache()};
  auto planner = make_planner("nn_copy", settings);
  int checked = 0;
  for (const auto& r : nuplan::find_scenarios(d, nuplan::ScenarioFilter::challenge())) {
    const nuplan::LogReader log(r.db_path);
    const scene::Scenario s = nuplan::load_scenario(log, r);
    const scene::Map map{nuplan::read_map(d.maps_root, r.map_name)};
    for (std::size_t i = 0; i < index->size(); ++i) {
      const NnIndex::Entry& e = index->entry(i);
      if (e.scenario_token != s.token) continue;
      planner->initialize({s.route_roadblock_ids, s.mission_goal, &map});
      const LogHistory h(s, e.iteration);
      const sim::Trajectory t = planner->compute_trajectory(h.input);
      // The frame itself is the nearest (its raster is rebuilt from what the cache
      // stored, clipped to a wider view: equal up to edge pixels).
      ASSERT_EQ(t.points().size(), e.expert.size() + 1) << s.token;
      const scene::Pose& ego = s.at(e.iteration).ego.rear_axle;
      for (std::size_t k = 0; k < e.expert.size(); ++k) {
        const scene::Point want = scene::to_global(ego, e.expert[k].point());
        const auto& p = t.points()[k + 1];
        EXPECT_NEAR(p.rear_axle.x, want.x, 1e-6) << s.token << " iteration " << e.iteration << " knot " << k;
        EXPECT_NEAR(p.rear_axle.y, want.y, 1e-6);
        EXPECT_EQ(p.time_us - h.input.time_us, static_cast<std::int64_t>(500000 * (k + 1)));
      }
      const auto* report = planner->last_step_report();
      ASSERT_NE(report, nullptr);
      ASSERT_EQ(report->stage_seconds.size(), 2u);
      EXPECT_EQ(report->stage_seconds[1].first, "nearest");
      ++checked;
      if (checked >= 4) return;
    }
  }
  EXPECT_GE(checked, 4) << "too few indexed frames found in their scenarios";
}

}  // namespace
}  // namespace hoplan::planners

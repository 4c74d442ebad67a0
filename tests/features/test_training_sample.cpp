// Training frames, targets and perturbation (host/features/training_sample.h) and the
// training cache (host/train/cache.h): closed-form targets, a recovery that is feasible
// and ends where it must, records that survive a round trip and fail clearly when
// damaged, a cache split by log.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <set>

#include "host/features/training_sample.h"
#include "host/synth/suite.h"
#include "host/train/cache.h"

namespace hoplan::features {
namespace {

namespace fs = std::filesystem;
using scene::Pose;

// An expert driving a circle arc of curvature k at speed v from the origin.
std::vector<Pose> arc_expert(double v, double k) {
  std::vector<Pose> e;
  for (int j = 1; j <= kTargetSteps; ++j) {
    const double s = v * kTargetStepS * j;
    if (std::abs(k) < 1e-9) e.push_back({s, 0, 0});
    else e.push_back({std::sin(k * s) / k, (1 - std::cos(k * s)) / k, k * s});
  }
  return e;
}

double peak_curvature(const Pose& start, const std::vector<Pose>& poses) {
  double peak = 0;
  Pose prev = start;
  for (const Pose& p : poses) {
    const double ds = scene::distance(prev.point(), p.point());
    if (ds > 0.25) peak = std::max(peak, std::abs(scene::wrap_angle(p.heading - prev.heading)) / ds);
    prev = p;
  }
  return peak;
}

TEST(Recovery, WithoutPerturbationItIsTheExpert) {
  const auto e = arc_expert(8.0, 0.01);
  const auto r = recovery_trajectory(e, {});
  ASSERT_TRUE(r);
  for (std::size_t j = 0; j < e.size(); ++j) {
    EXPECT_NEAR((*r)[j].x, e[j].x, 1e-6);
    EXPECT_NEAR((*r)[j].y, e[j].y, 1e-6);
    EXPECT_NEAR((*r)[j].heading, e[j].heading, 1e-6);
  }
}

TEST(Recovery, StartsAtThePerturbedPoseEndsOnTheExpertAndStaysFeasible) {
  // Straight at 10 m/s, pushed 0.5 m ahead, 1 m left and turned 0.25 rad left.
  const auto e = arc_expert(10.0, 0.0);
  const Perturbation p{0.5, 1.0, 0.25};
  const auto r = recovery_trajectory(e, p);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->back().x, e.back().x);
  EXPECT_EQ(r->back().y, e.back().y);
  EXPECT_EQ(r->back().heading, e.back().heading);
  // The first step leaves along the perturbed heading: 0.5 s at ~10 m/s from (0.5, 1).
  const Pose& first = r->front();
  EXPECT_NEAR(std::atan2(first.y - p.y, first.x - p.x), p.heading, 0.1);  // the chord of a curve turning back
  EXPECT_NEAR(scene::distance(first.point(), {p.x, p.y}), 5.0, 0.5);
  // Heading left, the car drifts on a little, then is back on the lane after 4 s
  // (40 m at 10 m/s) and stays there.
  double peak = 0;
  for (const Pose& q : *r) peak = std::max(peak, q.y);
  EXPECT_LT(peak, 2.5);
  for (std::size_t j = 8; j < r->size(); ++j) {
    EXPECT_NEAR((*r)[j].y, 0.0, 1e-9) << j;
    EXPECT_NEAR((*r)[j].heading, 0.0, 1e-9) << j;
  }
  const solver::Bounds b;
  EXPECT_LE(peak_curvature({p.x, p.y, p.heading}, *r), b.curvature);
}

TEST(Recovery, RandomPerturbationsOfCurvedExpertsAreFeasibleOrRefused) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> speed(1.0, 20.0), curv(-0.05, 0.05);
  int accepted = 0;
  const solver::Bounds b;
  for (int i = 0; i < 300; ++i) {
    const auto e = arc_expert(speed(rng), curv(rng));
    const Perturbation p = draw_perturbation(rng);
    EXPECT_GE(p.x, 0.0);
    EXPECT_LE(p.x, 1.0);
    EXPECT_LE(std::abs(p.y), 1.0);
    EXPECT_LE(std::abs(p.heading), 0.25);
    const auto r = recovery_trajectory(e, p);
    if (!r) continue;
    ++accepted;
    EXPECT_EQ(r->back().x, e.back().x);
    EXPECT_LE(peak_curvature({p.x, p.y, p.heading}, *r), std::max(b.curvature, 1.05 * peak_curvature({}, e)) + 1e-9);
  }
  EXPECT_GT(accepted, 200);  // most are feasible; the slowest experts are refused
}

TEST(Recovery, AnExpertThatBarelyMovesIsNotPerturbed) {
  EXPECT_FALSE(recovery_trajectory(arc_expert(0.5, 0.0), {0.5, 0.5, 0.1}));  // 4 m in 8 s
}

TrainingFrame straight_frame() {
  TrainingFrame f;
  f.scenario_token = "t";
  f.speed = 15.0f;
  f.expert = arc_expert(10.0, 0.0);
  f.agents.assign(kTargetSteps, {});
  // A 4 x 2 m car 20 m ahead, edges on pixel boundaries: 8 x 4 pixels of occupancy.
  for (int t = 0; t < kTargetSteps; ++t) f.agents[static_cast<std::size_t>(t)].push_back({20.0f, 0.0f, 0.0f, 4.0f, 2.0f});
  f.scene.polygons.push_back({{{-30, -2}, {30, -2}, {30, 2}, {-30, 2}}, kChannelRoad, 0.5f});
  f.scene.boxes.push_back({{20, 0}, 0.0, 4.0, 2.0, kChannelAgents, 1.0f});
  return f;
}

TEST(Perturb, MovesEveryPrimitiveAndBoxIntoTheNewFrame) {
  const TrainingFrame f = straight_frame();
  const auto p = perturb(f, {1.0, 0.0, 0.0});
  ASSERT_TRUE(p);
  EXPECT_DOUBLE_EQ(p->scene.boxes[0].center.x, 19.0);
  EXPECT_DOUBLE_EQ(p->scene.polygons[0].points[0].x, -31.0);
  EXPECT_FLOAT_EQ(p->agents[3][0].x, 19.0f);
  EXPECT_NEAR(p->expert.back().x, f.expert.back().x - 1.0, 1e-9);
  // A turn of the frame: a point ahead ends up to the right.
  const auto q = perturb(f, {0.0, 0.0, 0.2});
  ASSERT_TRUE(q);
  EXPECT_NEAR(q->scene.boxes[0].center.x, 20 * std::cos(0.2), 1e-9);
  EXPECT_NEAR(q->scene.boxes[0].center.y, -20 * std::sin(0.2), 1e-9);
  EXPECT_NEAR(q->scene.boxes[0].heading, -0.2, 1e-12);
}

TEST(Targets, GaussianPeaksAtOneOnThePixelOfThePoint) {
  const auto& g = kernels::kHeatmapGrid;
  std::vector<float> plane(static_cast<std::size_t>(g.rows * g.cols), 0.0f);
  splat_gaussian(g, {10.1, -3.1}, 1.0, plane.data());
  int row, col;
  ASSERT_TRUE(g.pixel_of({10.1, -3.1}, row, col));
  auto at = [&](int r, int c) { return plane[static_cast<std::size_t>(r * g.cols + c)]; };
  EXPECT_EQ(at(row, col), 1.0f);
  EXPECT_NEAR(at(row + 4, col), std::exp(-0.5), 1e-6);  // 4 px = 1 m = one sigma
  EXPECT_NEAR(at(row + 3, col + 3), std::exp(-18.0 / 32.0), 1e-6);
  EXPECT_EQ(at(row + 13, col), 0.0f);  // beyond 3 sigma
  std::vector<float> empty(plane.size(), 0.0f);
  splat_gaussian(g, {80.0, 0.0}, 1.0, empty.data());  // outside the grid
  for (float v : empty) ASSERT_EQ(v, 0.0f);
}

TEST(Targets, SampleOfAStraightFrameHasClosedFormTargets) {
  SampleBuilder b;
  TrainingSample s;
  b.build(straight_frame(), s);
  ASSERT_EQ(s.raster.size(), 6u * 224 * 224);
  ASSERT_EQ(s.heatmap.size(), 16u * 448 * 448);
  ASSERT_EQ(s.occupancy.size(), 16u * 224 * 224);
  // Trajectory: 10 m/s for 0.5 s steps.
  for (int t = 0; t < kTargetSteps; ++t) {
    EXPECT_FLOAT_EQ(s.trajectory[static_cast<std::size_t>(3 * t)], 5.0f * static_cast<float>(t + 1));
    EXPECT_FLOAT_EQ(s.trajectory[static_cast<std::size_t>(3 * t + 1)], 0.0f);
  }
  // Occupancy: 32 pixels per step.
  for (int t = 0; t < kTargetSteps; ++t) {
    double n = 0;
    for (int k = 0; k < 224 * 224; ++k) n += s.occupancy[static_cast<std::size_t>(t * 224 * 224 + k)];
    EXPECT_EQ(n, 32.0) << t;
  }
  // Heatmap: one exact 1 per step at the expert's pixel while it is on the grid (56 m
  // ahead: steps 1..11 of 5 m each), none after.
  for (int t = 0; t < kTargetSteps; ++t) {
    int ones = 0;
    for (int k = 0; k < 448 * 448; ++k) ones += s.heatmap[static_cast<std::size_t>(t) * 448 * 448 + static_cast<std::size_t>(k)] == 1.0f;
    EXPECT_EQ(ones, 5.0 * (t + 1) < 56.0 ? 1 : 0) << t;
  }
  // Input: the ego box in channel 0, the speed plane at 15 / 30.
  EXPECT_EQ(s.raster[static_cast<std::size_t>(kChannelSpeed) * 224 * 224 + 1000], 0.5f);
  int row, col;
  ASSERT_TRUE(kernels::kRasterGrid.pixel_of({1.0, 0.2}, row, col));
  EXPECT_EQ(s.raster[static_cast<std::size_t>(row * 224 + col)], 1.0f);
}

TEST(Cache, RecordsRoundTripAndDamagedOnesFailNamingTheFrame) {
  const TrainingFrame f = straight_frame();
  const auto blob = train::encode_frame(f);
  const TrainingFrame g = train::decode_frame(blob.data(), blob.size(), "frame 7");
  ASSERT_EQ(g.expert.size(), f.expert.size());
  EXPECT_FLOAT_EQ(static_cast<float>(g.expert[4].x), static_cast<float>(f.expert[4].x));
  ASSERT_EQ(g.scene.polygons.size(), 1u);
  EXPECT_EQ(g.scene.polygons[0].points.size(), 4u);
  EXPECT_EQ(g.scene.boxes[0].channel, kChannelAgents);
  EXPECT_EQ(g.agents[15][0].length, 4.0f);
  EXPECT_EQ(g.speed, 15.0f);
  auto expect_error = [](std::vector<unsigned char> b) {
    try {
      train::decode_frame(b.data(), b.size(), "frame 7");
      ADD_FAILURE() << "accepted a damaged record";
    } catch (const train::CacheError& e) {
      EXPECT_NE(std::string(e.what()).find("frame 7: corrupt frame record"), std::string::npos) << e.what();
    }
  };
  expect_error({});
  expect_error(std::vector<unsigned char>(blob.begin(), blob.begin() + static_cast<std::ptrdiff_t>(blob.size() / 2)));
  auto flipped = blob;
  flipped[blob.size() / 2] ^= 0xff;
  expect_error(flipped);
  auto huge = blob;
  huge[3] = 0x7f;  // claims a 2 GB record
  expect_error(huge);
}

class CacheOnASuite : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("hoplan-cache-test-" + std::to_string(::getpid()));
    synth::SuiteOptions o;
    o.types = {"starting_left_turn", "following_lane_with_lead"};
    o.per_type = 3;
    o.seed = 3;
    o.town_seed = 40;
    o.out_dir = (root_ / "suite").string();
    o.threads = 2;
    synth::generate_suite(o);
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static inline fs::path root_;
};

TEST_F(CacheOnASuite, SplitsByLogCapsPerTypeAndIsDeterministic) {
  train::CacheOptions o;
  o.dataset = (root_ / "suite").string();
  o.out = (root_ / "a.cache").string();
  o.per_type = 40;
  o.every = 10;
  o.val_fraction = 0.34;
  o.seed = 2;
  o.threads = 2;
  const train::CacheSummary s = train::build_cache(o);
  EXPECT_EQ(s.logs, 6);
  EXPECT_EQ(s.val_logs, 2);
  EXPECT_GT(s.train_frames, 30);
  EXPECT_GT(s.val_frames, 10);
  EXPECT_LE(s.train_frames + s.val_frames, 80);  // two types, at most 40 each
  const train::Cache c(o.out);
  std::set<std::string> train_logs, val_logs;
  std::map<std::string, int> per_type;
  for (const auto& f : c.frames("train")) train_logs.insert(f.log_name), ++per_type[f.scenario_type];
  for (const auto& f : c.frames("val")) val_logs.insert(f.log_name), ++per_type[f.scenario_type];
  for (const auto& l : val_logs) EXPECT_FALSE(train_logs.count(l)) << l << " is in both splits";
  for (const auto& [type, n] : per_type) EXPECT_LE(n, 40) << type;
  // A frame reads back whole.
  const auto f = c.read(c.frames("train").front().id);
  EXPECT_EQ(f.expert.size(), 16u);
  EXPECT_FALSE(f.scene.polygons.empty());
  // The same options give the same file; an existing cache is not replaced silently.
  o.out = (root_ / "b.cache").string();
  train::build_cache(o);
  EXPECT_EQ(c.frames("train").size(), train::Cache(o.out).frames("train").size());
  EXPECT_THROW(train::build_cache(o), train::CacheError);
}

TEST_F(CacheOnASuite, BadInputIsOneClearMessage) {
  train::CacheOptions o;
  o.dataset = (root_ / "missing").string();
  o.out = (root_ / "c.cache").string();
  EXPECT_THROW(train::build_cache(o), train::CacheError);
  EXPECT_FALSE(fs::exists(o.out));
  // Not a cache: a nuPlan log.
  std::string log;
  for (const auto& e : fs::recursive_directory_iterator(root_ / "suite"))
    if (e.path().extension() == ".db") log = e.path().string();
  try {
    train::Cache c(log);
    FAIL() << "opened a log as a cache";
  } catch (const train::CacheError& e) {
    EXPECT_NE(std::string(e.what()).find("not a hoplan training cache"), std::string::npos) << e.what();
  }
  EXPECT_THROW(train::Cache((root_ / "nothing.cache").string()), train::CacheError);
}

}  // namespace
}  // namespace hoplan::features

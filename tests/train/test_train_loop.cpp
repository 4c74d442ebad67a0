// The training run on a tiny cache of the synthetic world: the loss falls, one batch is
// overfit, a resumed run equals an uninterrupted one bit for bit, two Gloo ranks at
// half the batch equal one rank, and bad input is one clear message.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "host/nn/safetensors.h"
#include "host/synth/suite.h"
#include "host/train/cache.h"
#include "host/train/trainer.h"

namespace hoplan::train {
namespace {

namespace fs = std::filesystem;

// The logged loss of every step of a run (train.csv's fourth column).
std::vector<double> logged_losses(const TrainOptions& o) {
  std::ifstream csv(o.out_dir + "/train.csv");
  std::string line;
  std::getline(csv, line);
  std::vector<double> v;
  while (std::getline(csv, line)) {
    std::stringstream ss(line);
    std::string cell;
    for (int i = 0; i < 4; ++i) std::getline(ss, cell, ',');
    v.push_back(std::stod(cell));
  }
  return v;
}

class Training : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = fs::temp_directory_path() / ("hoplan-train-test-" + std::to_string(::getpid()));
    synth::SuiteOptions s;
    s.types = {"starting_right_turn", "following_lane_with_lead"};
    s.per_type = 2;
    s.seed = 8;
    s.town_seed = 60;
    s.out_dir = (root_ / "suite").string();
    s.threads = 2;
    synth::generate_suite(s);
    CacheOptions c;
    c.dataset = s.out_dir;
    c.out = cache();
    c.every = 15;
    c.val_fraction = 0.25;
    c.threads = 2;
    build_cache(c);
  }
  static void TearDownTestSuite() { fs::remove_all(root_); }
  static std::string cache() { return (root_ / "tiny.cache").string(); }
  static TrainOptions options(const std::string& name) {
    TrainOptions o;
    o.cache = cache();
    o.out_dir = (root_ / name).string();
    o.batch = 2;
    o.epochs = 50;
    o.threads = 1;
    o.loader_workers = 2;
    o.val_frames = 4;
    o.quiet = true;
    o.seed = 5;
    return o;
  }
  static std::map<std::string, nn::FloatArray> weights(const TrainOptions& o) {
    const nn::SafeTensors st = nn::SafeTensors::open(o.out_dir + "/model.safetensors");
    std::map<std::string, nn::FloatArray> w;
    for (const auto& n : st.names()) w.emplace(n, st.read(n));
    return w;
  }
  static inline fs::path root_;
};

TEST_F(Training, OneBatchIsOverfit) {
  TrainOptions o = options("overfit");
  o.train_frames = 2;  // one batch, seen every step
  o.perturb_probability = 0;
  o.lr = 2e-3;
  o.max_steps = 30;
  const TrainResult r = run_training(o);
  EXPECT_EQ(r.steps, 30);
  EXPECT_LT(r.last_loss, 0.5 * r.first_loss) << r.first_loss << " -> " << r.last_loss;
  // What a run leaves behind.
  for (const char* f : {"checkpoint.pt", "model.safetensors", "train.csv", "options.json", "loss.png"})
    EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / f)) << f;
  EXPECT_EQ(logged_losses(o).size(), 30u);
}

TEST_F(Training, TheLossFallsOnTheCacheInAFewSteps) {
  // Eight frames in batches of four: epochs 1 and 5 see the same frames.
  TrainOptions o = options("few");
  o.batch = 4;
  o.train_frames = 8;
  o.perturb_probability = 0;
  o.lr = 1e-3;
  o.max_steps = 10;
  const TrainResult r = run_training(o);
  // The first epoch's loss against the fifth's.
  const std::vector<double> losses = logged_losses(o);
  ASSERT_EQ(losses.size(), 10u);
  EXPECT_LT(losses[8] + losses[9], 0.9 * (losses[0] + losses[1]));
  EXPECT_TRUE(std::isfinite(r.last_loss));
}

TEST_F(Training, AResumedRunEqualsAnUninterruptedOne) {
  TrainOptions whole = options("whole");
  whole.max_steps = 6;
  whole.perturb_probability = 0.5;
  run_training(whole);
  TrainOptions part = options("part");
  part.max_steps = 3;
  part.perturb_probability = 0.5;
  run_training(part);
  part.max_steps = 6;
  part.resume = true;
  run_training(part);
  const auto a = weights(whole), b = weights(part);
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, t] : a) {
    ASSERT_EQ(t.data.size(), b.at(name).data.size()) << name;
    EXPECT_EQ(t.data, b.at(name).data) << name;
  }
  // The CSV holds each step once.
  EXPECT_EQ(logged_losses(part).size(), 6u);
}

TEST_F(Training, BadInputIsOneClearMessage) {
  TrainOptions o = options("bad");
  o.cache = (root_ / "nothing.cache").string();
  EXPECT_THROW(run_training(o), TrainError);
  o = options("bad");
  o.resume = true;
  try {
    run_training(o);
    FAIL() << "resumed without a checkpoint";
  } catch (const TrainError& e) {
    EXPECT_NE(std::string(e.what()).find("no checkpoint"), std::string::npos) << e.what();
  }
  o = options("bad2");
  o.max_steps = 1;
  run_training(o);
  EXPECT_THROW(run_training(o), TrainError);  // a run is there: --resume or --overwrite
  o.resume = true;
  o.lr = 1e-3;  // not the run it was
  try {
    run_training(o);
    FAIL() << "resumed with other options";
  } catch (const TrainError& e) {
    EXPECT_NE(std::string(e.what()).find("option lr"), std::string::npos) << e.what();
  }
  o = options("bad3");
  o.batch = 1000;
  EXPECT_THROW(run_training(o), TrainError);  // fewer frames than a batch
}

// Two hoplan-train processes over Gloo (batch 2 each) against one at batch 4.
TEST_F(Training, TwoGlooRanksAtHalfTheBatchEqualOneRank) {
  const std::string cli = HOPLAN_TRAIN_CLI;
  auto command = [&](const std::string& out, const std::string& env) {
    return env + " " + cli + " " + cache() + " --out " + (root_ / out).string() +
           " --batch 4 --max-steps 3 --threads 1 --workers 1 --seed 5 --lr 1e-3 --val-frames 0 --quiet --overwrite";
  };
  ASSERT_EQ(std::system(command("one", "").c_str()), 0);
  std::mt19937 rng(static_cast<unsigned>(::getpid()));
  const int port = 20000 + static_cast<int>(rng() % 20000);
  const std::string env = "WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port);
  // Rank 0 in the background, waited for by its pid: `wait %1` fails with "no such job"
  // when rank 0 has already finished and been reaped (seen under ASan's slower start).
  const std::string both = "(" + command("two", "RANK=0 " + env) + " & p0=$!; " + command("two", "RANK=1 " + env) +
                           " > /dev/null; r1=$?; wait $p0; r0=$?; exit $((r0 | r1)))";
  ASSERT_EQ(std::system(("bash -c '" + both + "'").c_str()), 0);
  TrainOptions one = options("one"), two = options("two");
  // Every step's loss (the forward with BatchNorm statistics over both ranks) agrees: the
  // first to 1e-5, before any update; the later ones to 1e-4, after Adam steps on gradients
  // summed in another order (measured 2.2e-5 and 3.7e-5 at steps 2 and 3 on the world of
  // 2026-12-24, under 1e-5 on the one before).
  const auto la = logged_losses(one), lb = logged_losses(two);
  ASSERT_EQ(la.size(), 3u);
  ASSERT_EQ(lb.size(), 3u);
  for (std::size_t i = 0; i < la.size(); ++i) EXPECT_NEAR(lb[i], la[i], (i == 0 ? 1e-5 : 1e-4) * la[i]) << "step " << i + 1;
  // And the trained networks compute nearly the same: heatmap and occupancy within 2e-3
  // (relative L2), the trajectory within 5e-2 (measured 3e-4, 8e-4, 2e-2). Weights are
  // compared through what they compute, not one by one: Adam divides each gradient by
  // its own magnitude, so parameters whose gradient is float noise (behind each block's
  // zero-initialised BatchNorm) move by noise-driven amounts; the trajectory after three
  // steps is small and reads those most.
  const nn::NetworkConfig c = nn::network_preset("hoplan-r18-small");
  Model ma(c, weights(one)), mb(c, weights(two));
  torch::manual_seed(3);
  const auto x = torch::rand({2, c.encoder.in_channels, 224, 224});
  const Outputs oa = ma.eval_forward(x), ob = mb.eval_forward(x);
  auto rel = [](const torch::Tensor& p, const torch::Tensor& q) { return ((p - q).norm() / q.norm()).item<double>(); };
  EXPECT_LT(rel(ob.trajectory, oa.trajectory), 5e-2);
  EXPECT_LT(rel(ob.heatmap, oa.heatmap), 2e-3);
  EXPECT_LT(rel(ob.occupancy, oa.occupancy), 2e-3);
  std::printf("2 ranks vs 1: losses %.2e %.2e %.2e, outputs %.2e %.2e %.2e\n", std::abs(lb[0] / la[0] - 1), std::abs(lb[1] / la[1] - 1),
              std::abs(lb[2] / la[2] - 1), rel(ob.trajectory, oa.trajectory), rel(ob.heatmap, oa.heatmap), rel(ob.occupancy, oa.occupancy));
}

}  // namespace
}  // namespace hoplan::train

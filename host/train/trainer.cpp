#include "host/train/trainer.h"
#include "host/io/atomic_file.h"

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "host/nn/safetensors.h"
#include "host/train/cache.h"
#include "host/train/loader.h"

namespace hoplan::train {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

std::uint64_t mix(std::uint64_t x) {  // splitmix64's finaliser
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
std::uint64_t hash3(std::uint64_t a, std::uint64_t b, std::uint64_t c) { return mix(mix(mix(a) ^ b) ^ c); }

// ---- data-parallel plumbing (c10d) ----

struct Distributed {
  int rank = 0, world = 1;
  c10::intrusive_ptr<c10d::ProcessGroup> pg;
  void allreduce_mean(torch::Tensor& t) const {
    if (world == 1) return;
    std::vector<torch::Tensor> v{t};
    pg->allreduce(v)->wait();
    t.div_(world);
  }
};
const Distributed* g_dist = nullptr;  // for the autograd function below

struct CrossRankMean : torch::autograd::Function<CrossRankMean> {
  static torch::Tensor forward(torch::autograd::AutogradContext*, torch::Tensor x) {
    torch::Tensor y = x.detach().clone();
    g_dist->allreduce_mean(y);
    return y;
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext*, torch::autograd::variable_list g) {
    torch::Tensor y = g[0].clone();
    g_dist->allreduce_mean(y);
    return {y};
  }
};

int env_int(const char* name, int fallback) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  try {
    return std::stoi(v);
  } catch (const std::exception&) {
    throw TrainError(std::string("environment variable ") + name + "='" + v + "' is not an integer");
  }
}

Distributed init_distributed() {
  Distributed d;
  d.world = env_int("WORLD_SIZE", 1);
  d.rank = env_int("RANK", 0);
  if (d.world < 1 || d.rank < 0 || d.rank >= d.world)
    throw TrainError("RANK=" + std::to_string(d.rank) + " WORLD_SIZE=" + std::to_string(d.world) + " is not a valid rank");
  if (d.world == 1) return d;
  const char* addr = std::getenv("MASTER_ADDR");
  const int port = env_int("MASTER_PORT", 29500);
  if (!addr || !*addr) throw TrainError("WORLD_SIZE > 1 needs MASTER_ADDR (and MASTER_PORT)");
  c10d::TCPStoreOptions so;
  so.port = static_cast<std::uint16_t>(port);
  so.isServer = d.rank == 0;
  so.numWorkers = static_cast<std::size_t>(d.world);
  so.timeout = std::chrono::seconds(300);
  auto store = c10::make_intrusive<c10d::TCPStore>(addr, so);
  auto opts = c10d::ProcessGroupGloo::Options::create();
  opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(addr));
  d.pg = c10::make_intrusive<c10d::ProcessGroupGloo>(store, d.rank, d.world, opts);
  return d;
}

// ---- files ----

void write_atomically(const std::string& path, const std::string& text) {
  try {
    io::write_file_atomic(path, text);
  } catch (const std::runtime_error& e) {
    throw TrainError(e.what());
  }
}

// The options that must match for a resume to continue the same run.
nlohmann::json run_identity(const TrainOptions& o) {
  return {{"cache", fs::absolute(o.cache).string()},
          {"preset", o.preset},
          {"epochs", o.epochs},
          {"batch", o.batch},
          {"lr", o.lr},
          {"weight_decay", o.weight_decay},
          {"milestones", o.milestones},
          {"gamma", o.gamma},
          {"perturb_probability", o.perturb_probability},
          {"lambda_imitation", o.losses.imitation},
          {"lambda_heatmap", o.losses.heatmap},
          {"lambda_occupancy", o.losses.occupancy},
          {"imitation_alpha", o.losses.imitation_alpha},
          {"seed", o.seed},
          {"train_frames", o.train_frames}};
}

std::string duration_text(double s) {
  char buf[64];
  if (s >= 3600) std::snprintf(buf, sizeof buf, "%dh%02dm", static_cast<int>(s / 3600), static_cast<int>(std::fmod(s, 3600) / 60));
  else if (s >= 60) std::snprintf(buf, sizeof buf, "%dm%02ds", static_cast<int>(s / 60), static_cast<int>(std::fmod(s, 60)));
  else std::snprintf(buf, sizeof buf, "%.0fs", s);
  return buf;
}

torch::Tensor view(std::vector<float>& v, std::vector<std::int64_t> shape) { return torch::from_blob(v.data(), shape, torch::kFloat32); }

struct BatchTensors {
  torch::Tensor input, trajectory, heatmap, occupancy;
};
BatchTensors tensors_of(Batch& b, int steps) {
  const std::int64_t n = b.size;
  const auto& g = kernels::kRasterGrid;
  const auto& h = kernels::kHeatmapGrid;
  const std::int64_t hs = steps, hw = static_cast<std::int64_t>(h.rows) * h.cols;
  return {view(b.raster, {n, features::kRasterChannels, g.rows, g.cols}), view(b.trajectory, {n, 3 * steps}),
          torch::from_blob(b.heatmap.data(), {n, hs, h.rows, h.cols}, {hw * hs, 1, h.cols * hs, hs}, torch::kFloat32),
          view(b.occupancy, {n, steps, g.rows, g.cols})};
}

}  // namespace

Evaluation evaluate_model(const std::string& cache_path, const std::string& weights_path, const std::string& preset,
                          int max_frames, int workers) {
  const nn::NetworkConfig config = nn::network_preset(preset);
  std::map<std::string, nn::FloatArray> w;
  {
    const nn::SafeTensors st = nn::SafeTensors::open(weights_path);
    for (const auto& n : st.names())
      if (!nn::is_ignored_tensor(n)) w.emplace(n, st.read(n));
  }
  Model model(config, w);
  std::vector<FrameInfo> frames;
  try {
    frames = Cache(cache_path).frames("val");
  } catch (const std::exception& e) {
    throw TrainError(e.what());
  }
  if (frames.empty()) throw TrainError(cache_path + ": no val frames");
  if (max_frames > 0 && static_cast<int>(frames.size()) > max_frames) frames.resize(static_cast<std::size_t>(max_frames));
  const int batch = 8;
  std::vector<std::vector<SamplePlan>> plans;
  for (std::size_t i = 0; i < frames.size(); i += batch) {
    std::vector<SamplePlan> b;
    for (std::size_t j = i; j < std::min(frames.size(), i + batch); ++j) b.push_back({frames[j].id, 0, false});
    plans.push_back(std::move(b));
  }
  Loader loader(cache_path, std::move(plans), workers);
  Evaluation ev;
  const int steps_at[3] = {1, 5, 15};  // 1 s, 3 s, 8 s
  std::vector<double> peak_err[3], traj_err[3];
  const LossWeights lw;
  const auto& hg = kernels::kHeatmapGrid;
  for (std::size_t i = 0; i < loader.size(); ++i) {
    Batch b = loader.next();
    BatchTensors t = tensors_of(b, config.steps);
    torch::NoGradGuard ng;
    const Outputs logits = model.forward(t.input, false);
    const Losses l = compute_losses(logits, t.trajectory, t.heatmap, t.occupancy, lw);
    ev.loss += b.size * l.total.item<double>();
    ev.imitation += b.size * l.imitation.item<double>();
    ev.heatmap += b.size * l.heatmap.item<double>();
    ev.occupancy += b.size * l.occupancy.item<double>();
    const torch::Tensor argmax = logits.heatmap.flatten(2).argmax(2);  // [B, T]
    for (int s = 0; s < b.size; ++s) {
      for (int k = 0; k < 3; ++k) {
        const int st = steps_at[k];
        const std::int64_t a = argmax[s][st].item<std::int64_t>();
        const kernels::Vec2 c = hg.pixel_center(static_cast<int>(a / hg.cols), static_cast<int>(a % hg.cols));
        const float* e = b.trajectory.data() + static_cast<std::size_t>(s * 3 * config.steps + 3 * st);
        peak_err[k].push_back(std::hypot(c.x - e[0], c.y - e[1]));
        const auto p = logits.trajectory[s];
        traj_err[k].push_back(std::hypot(p[3 * st].item<double>() - e[0], p[3 * st + 1].item<double>() - e[1]));
      }
    }
    ev.frames += b.size;
  }
  const double n = static_cast<double>(ev.frames);
  ev.loss /= n, ev.imitation /= n, ev.heatmap /= n, ev.occupancy /= n;
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  for (int k = 0; k < 3; ++k) {
    ev.peak_median_error_m[k] = median(peak_err[k]);
    ev.trajectory_median_error_m[k] = median(traj_err[k]);
  }
  ev.peak_within_1m_at_1s = static_cast<double>(std::count_if(peak_err[0].begin(), peak_err[0].end(), [](double d) { return d <= 1.0; })) / n;
  ev.peak_within_3m_at_3s = static_cast<double>(std::count_if(peak_err[1].begin(), peak_err[1].end(), [](double d) { return d <= 3.0; })) / n;
  return ev;
}

double scheduled_lr(const TrainOptions& o, int epoch) {
  double lr = o.lr;
  for (double m : o.milestones)
    if (epoch >= static_cast<int>(std::lround(m * o.epochs))) lr *= o.gamma;
  return lr;
}

TrainResult run_training(const TrainOptions& o) {
  if (o.batch < 1 || o.epochs < 1) throw TrainError("--batch and --epochs must be at least 1");
  if (!(o.perturb_probability >= 0 && o.perturb_probability <= 1)) throw TrainError("--perturb must lie in [0, 1]");
  const nn::NetworkConfig config = [&] {
    try {
      return nn::network_preset(o.preset);
    } catch (const std::exception& e) {
      throw TrainError(e.what());
    }
  }();
  if (config.steps != features::kTargetSteps)
    throw TrainError("preset " + o.preset + " predicts " + std::to_string(config.steps) + " steps; targets have " +
                     std::to_string(features::kTargetSteps));
  Distributed dist = init_distributed();
  g_dist = &dist;
  if (o.batch % dist.world != 0)
    throw TrainError("--batch " + std::to_string(o.batch) + " does not split evenly over " + std::to_string(dist.world) + " ranks");
  const int local_batch = o.batch / dist.world;
  const bool lead = dist.rank == 0;
  if (o.threads > 0) torch::set_num_threads(o.threads);

  std::vector<FrameInfo> train_frames, val_frames;
  {
    std::unique_ptr<Cache> cache;
    try {
      cache = std::make_unique<Cache>(o.cache);
    } catch (const std::exception& e) {
      throw TrainError(e.what());
    }
    train_frames = cache->frames("train");
    val_frames = cache->frames("val");
  }
  if (o.train_frames > 0 && static_cast<std::int64_t>(train_frames.size()) > o.train_frames)
    train_frames.resize(static_cast<std::size_t>(o.train_frames));
  if (static_cast<int>(train_frames.size()) < o.batch)
    throw TrainError(o.cache + ": " + std::to_string(train_frames.size()) + " train frames, fewer than one batch of " +
                     std::to_string(o.batch));
  if (static_cast<int>(val_frames.size()) > o.val_frames) val_frames.resize(static_cast<std::size_t>(std::max(0, o.val_frames)));
  const std::int64_t steps_per_epoch = static_cast<std::int64_t>(train_frames.size()) / o.batch;
  std::int64_t total_steps = steps_per_epoch * o.epochs;
  if (o.max_steps > 0) total_steps = std::min(total_steps, o.max_steps);

  // Output directory and resume.
  const fs::path out(o.out_dir);
  const fs::path ckpt = out / "checkpoint.pt", train_csv = out / "train.csv", val_csv = out / "val.csv",
                 options_json = out / "options.json";
  const nlohmann::json identity = run_identity(o);
  if (lead) {
    if (o.resume) {
      if (!fs::exists(ckpt)) throw TrainError(ckpt.string() + ": no checkpoint to resume from");
      std::ifstream f(options_json);
      nlohmann::json saved;
      try {
        saved = nlohmann::json::parse(f).at("run");
      } catch (const std::exception& e) {
        throw TrainError(options_json.string() + ": unreadable (" + e.what() + ")");
      }
      for (const auto& [k, v] : identity.items())
        if (saved.value(k, nlohmann::json()) != v)
          throw TrainError("--resume: option " + k + " was " + saved.value(k, nlohmann::json()).dump() + ", now " + v.dump() +
                           " (" + options_json.string() + ")");
    } else if (fs::exists(ckpt) && !o.overwrite) {
      throw TrainError(o.out_dir + " holds a run (--resume continues it, --overwrite starts over)");
    } else {
      fs::create_directories(out);
      for (const fs::path& p : {ckpt, train_csv, val_csv}) fs::remove(p);
      write_atomically(options_json.string(), nlohmann::json{{"run", identity},
                                                             {"world", dist.world},
                                                             {"steps_per_epoch", steps_per_epoch},
                                                             {"train_frames", train_frames.size()},
                                                             {"val_frames", val_frames.size()}}.dump(2) + "\n");
    }
  }

  Model model(config, static_cast<std::uint32_t>(o.seed));
  torch::optim::Adam opt(model.parameters(), torch::optim::AdamOptions(o.lr).weight_decay(o.weight_decay));
  std::int64_t step = 0;
  if (o.resume) {
    torch::serialize::InputArchive a;
    try {
      a.load_from(ckpt.string());
      for (auto& [name, t] : model.params()) {
        torch::NoGradGuard ng;
        torch::Tensor v;
        a.read("param/" + name, v);
        t.copy_(v);
      }
      for (auto& [name, t] : model.buffers()) {
        torch::Tensor v;
        a.read("buffer/" + name, v);
        t.copy_(v);
      }
      torch::serialize::InputArchive oa;
      a.read("optimizer", oa);
      opt.load(oa);
      torch::Tensor s;
      a.read("step", s);
      step = s.item<std::int64_t>();
    } catch (const c10::Error& e) {
      throw TrainError(ckpt.string() + ": not a checkpoint of this run (" + std::string(e.what_without_backtrace()) + ")");
    }
    if (lead) {  // the CSV rows past the checkpoint are redone
      for (const fs::path& p : {train_csv, val_csv}) {
        if (!fs::exists(p)) continue;
        std::ifstream f(p);
        std::string line, kept;
        std::getline(f, line);
        kept = line + "\n";
        while (std::getline(f, line)) {
          const std::int64_t row_step = std::stoll(line.substr(0, line.find(',')));
          if (row_step <= step) kept += line + "\n";
        }
        write_atomically(p.string(), kept);
      }
    }
  }
  auto save_checkpoint = [&] {
    if (!lead) return;
    torch::serialize::OutputArchive a;
    for (const auto& [name, t] : model.params()) a.write("param/" + name, t.detach());
    for (const auto& [name, t] : model.buffers()) a.write("buffer/" + name, t, true);
    torch::serialize::OutputArchive oa;
    opt.save(oa);
    a.write("optimizer", oa);
    a.write("step", torch::tensor(step, torch::kInt64));
    const std::string tmp = ckpt.string() + ".tmp";
    a.save_to(tmp);
    fs::rename(tmp, ckpt);
    const int epoch = static_cast<int>(step / steps_per_epoch);
    nn::write_safetensors((out / "model.safetensors").string(), model.export_weights(),
                          {{"preset", o.preset}, {"step", std::to_string(step)}, {"epoch", std::to_string(epoch)},
                           {"cache", fs::absolute(o.cache).string()}, {"seed", std::to_string(o.seed)}});
  };

  // The batches: per epoch a seeded permutation; this rank's slice of each batch.
  auto plan_epoch = [&](int epoch, std::int64_t first_batch, std::int64_t last_batch) {
    std::vector<std::size_t> order(train_frames.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::mt19937_64 rng(hash3(o.seed, static_cast<std::uint64_t>(epoch), 0x5eed));
    std::shuffle(order.begin(), order.end(), rng);
    std::vector<std::vector<SamplePlan>> plans;
    for (std::int64_t b = first_batch; b < last_batch; ++b) {
      std::vector<SamplePlan> batch;
      for (int j = dist.rank * local_batch; j < (dist.rank + 1) * local_batch; ++j) {
        const std::size_t pos = static_cast<std::size_t>(b * o.batch + j);
        const std::uint64_t h = hash3(o.seed, static_cast<std::uint64_t>(epoch), pos);
        const double u = static_cast<double>(h >> 11) * 0x1.0p-53;
        batch.push_back({train_frames[order[pos]].id, mix(h), u < o.perturb_probability});
      }
      plans.push_back(std::move(batch));
    }
    return plans;
  };

  auto validate = [&](int epoch) {
    if (!lead || val_frames.empty()) return;
    torch::NoGradGuard ng;
    std::vector<std::vector<SamplePlan>> plans;
    for (std::size_t i = 0; i < val_frames.size(); i += static_cast<std::size_t>(local_batch)) {
      std::vector<SamplePlan> b;
      for (std::size_t j = i; j < std::min(val_frames.size(), i + static_cast<std::size_t>(local_batch)); ++j)
        b.push_back({val_frames[j].id, 0, false});
      plans.push_back(std::move(b));
    }
    Loader loader(o.cache, std::move(plans), o.loader_workers);
    double sums[4] = {0, 0, 0, 0};
    double n = 0;
    for (std::size_t i = 0; i < loader.size(); ++i) {
      Batch b = loader.next();
      BatchTensors t = tensors_of(b, config.steps);
      const Outputs pred = model.forward(t.input, false);
      const Losses l = compute_losses(pred, t.trajectory, t.heatmap, t.occupancy, o.losses);
      const double w = static_cast<double>(b.size);
      sums[0] += w * l.total.item<double>();
      sums[1] += w * l.imitation.item<double>();
      sums[2] += w * l.heatmap.item<double>();
      sums[3] += w * l.occupancy.item<double>();
      n += b.size;
    }
    const bool header = !fs::exists(val_csv);
    std::ofstream f(val_csv, std::ios::app);
    f.precision(9);
    if (header) f << "step,epoch,loss,imitation,heatmap,occupancy,frames\n";
    f << step << ',' << epoch << ',' << sums[0] / n << ',' << sums[1] / n << ',' << sums[2] / n << ',' << sums[3] / n << ','
      << static_cast<long long>(n) << '\n';
    if (!o.quiet)
      std::fprintf(stderr, "validation after epoch %d: loss %.4f (imitation %.4f, heatmap %.4f, occupancy %.5f) on %lld frames\n",
                   epoch + 1, sums[0] / n, sums[1] / n, sums[2] / n, sums[3] / n, static_cast<long long>(n));
  };

  TrainResult result;
  result.rank = dist.rank;
  result.world = dist.world;
  const auto t_start = Clock::now();
  auto t_ckpt = Clock::now(), t_print = Clock::now() - std::chrono::hours(1);
  std::int64_t samples_done = 0;
  double loader_wait = 0;
  bool first = true;
  BatchSync sync{[](const torch::Tensor& x) { return CrossRankMean::apply(x); }, dist.world};
  while (step < total_steps) {
    const int epoch = static_cast<int>(step / steps_per_epoch);
    const std::int64_t first_batch = step % steps_per_epoch;
    const std::int64_t last_batch = std::min(steps_per_epoch, first_batch + (total_steps - step));
    const double lr = scheduled_lr(o, epoch);
    for (auto& g : opt.param_groups()) static_cast<torch::optim::AdamOptions&>(g.options()).lr(lr);
    Loader loader(o.cache, plan_epoch(epoch, first_batch, last_batch), o.loader_workers);
    for (std::int64_t bi = first_batch; bi < last_batch; ++bi) {
      const auto t0 = Clock::now();
      Batch b = loader.next();
      const auto t1 = Clock::now();
      loader_wait += std::chrono::duration<double>(t1 - t0).count();
      BatchTensors t = tensors_of(b, config.steps);
      const Outputs pred = model.forward(t.input, true, dist.world > 1 ? &sync : nullptr);
      const Losses l = compute_losses(pred, t.trajectory, t.heatmap, t.occupancy, o.losses);
      opt.zero_grad();
      l.total.backward();
      if (dist.world > 1) {
        std::vector<torch::Tensor> grads;
        for (const auto& p : model.parameters()) grads.push_back(p.grad().reshape({-1}));  // NCHW order (weights are channels-last)
        torch::Tensor flat = torch::cat(grads);
        dist.allreduce_mean(flat);
        std::int64_t at = 0;
        for (const auto& p : model.parameters()) {
          const std::int64_t n = p.numel();
          p.mutable_grad().copy_(flat.slice(0, at, at + n).view_as(p));
          at += n;
        }
      }
      opt.step();
      ++step;
      samples_done += o.batch;
      torch::Tensor logged = torch::stack({l.total.detach(), l.imitation.detach(), l.heatmap.detach(), l.occupancy.detach()});
      dist.allreduce_mean(logged);
      const double loss = logged[0].item<double>();
      if (first) result.first_loss = loss;
      first = false;
      result.last_loss = loss;
      const double elapsed = std::chrono::duration<double>(Clock::now() - t_start).count();
      const double rate = static_cast<double>(samples_done) / elapsed;
      if (lead) {
        const bool header = !fs::exists(train_csv);
        std::ofstream f(train_csv, std::ios::app);
        f.precision(9);
        if (header) f << "step,epoch,lr,loss,imitation,heatmap,occupancy,samples_per_s,perturbed\n";
        f << step << ',' << epoch << ',' << lr << ',' << loss << ',' << logged[1].item<double>() << ',' << logged[2].item<double>()
          << ',' << logged[3].item<double>() << ',' << rate << ',' << b.perturbed << '\n';
        if (!o.quiet && (Clock::now() - t_print > std::chrono::seconds(10) || step == total_steps)) {
          t_print = Clock::now();
          const double eta = static_cast<double>(total_steps - step) * o.batch / std::max(rate, 1e-9);
          std::fprintf(stderr,
                       "epoch %d/%d  step %lld/%lld  loss %.4f (imitation %.3f, heatmap %.3f, occupancy %.5f)  lr %.1e  "
                       "%.1f samples/s  loader wait %.0f%%  ETA %s\n",
                       epoch + 1, o.epochs, static_cast<long long>(step), static_cast<long long>(total_steps), loss,
                       logged[1].item<double>(), logged[2].item<double>(), logged[3].item<double>(), lr, rate,
                       100.0 * loader_wait / elapsed, duration_text(eta).c_str());
        }
      }
      if (Clock::now() - t_ckpt > std::chrono::duration<double>(60.0 * o.checkpoint_minutes)) {
        save_checkpoint();
        t_ckpt = Clock::now();
      }
    }
    if (step % steps_per_epoch == 0) validate(epoch);
  }
  save_checkpoint();
  if (lead && fs::exists(train_csv)) write_loss_curves(train_csv.string(), val_csv.string(), (out / "loss.png").string());
  result.steps = step;
  result.samples_per_s = static_cast<double>(samples_done) / std::max(1e-9, std::chrono::duration<double>(Clock::now() - t_start).count());
  g_dist = nullptr;
  return result;
}

}  // namespace hoplan::train

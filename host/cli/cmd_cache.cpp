// hoplan cache: frames of a nuPlan-layout dataset for training (host/train/cache.h).
#include <cstdio>
#include <memory>

#include "host/cli/commands.h"
#include "host/cli/progress.h"
#include "host/train/cache.h"

namespace hoplan::cli {

namespace {

struct CacheArgs {
  train::CacheOptions options;
  std::string split = "val=0.1";
};

void run_cache(CacheArgs& a) {
  const std::string prefix = "val=";
  if (a.split.rfind(prefix, 0) != 0) throw std::invalid_argument("--split must read val=FRACTION, got '" + a.split + "'");
  try {
    std::size_t used = 0;
    a.options.val_fraction = std::stod(a.split.substr(prefix.size()), &used);
    if (used != a.split.size() - prefix.size()) throw std::invalid_argument("trailing characters");
  } catch (const std::exception&) {
    throw std::invalid_argument("--split must read val=FRACTION, got '" + a.split + "'");
  }
  auto bar = std::make_shared<ProgressBar>("scenarios");
  a.options.progress = [bar](int done, int total) { bar->update(done, total); };
  const train::CacheSummary s = train::build_cache(a.options);
  const std::int64_t frames = s.train_frames + s.val_frames;
  std::printf("%s: %lld train + %lld val frames from %d scenarios of %d logs (%d logs held out for val)\n",
              a.options.out.c_str(), static_cast<long long>(s.train_frames), static_cast<long long>(s.val_frames), s.scenarios,
              s.logs, s.val_logs);
  std::printf("%.1f KB a frame, %.1f frames/s (%.1f s)\n", frames > 0 ? static_cast<double>(s.bytes) / static_cast<double>(frames) / 1024.0 : 0.0,
              s.seconds > 0 ? static_cast<double>(frames) / s.seconds : 0.0, s.seconds);
}

}  // namespace

void add_cache(CLI::App& app) {
  auto* cmd = app.add_subcommand("cache", "Sample training frames of a nuPlan-format dataset into a training cache");
  auto a = std::make_shared<CacheArgs>();
  cmd->add_option("dataset", a->options.dataset, "Dataset directory (maps/ and data/)")->required();
  cmd->add_option("--out", a->options.out, "The cache file to write (SQLite)")->required();
  cmd->add_option("--per-type", a->options.per_type, "At most this many frames per scenario type")->check(CLI::Range(1, 100000000));
  cmd->add_option("--every", a->options.every, "Sample every K-th iteration (0.1 s) of each scenario")->check(CLI::Range(1, 100000));
  cmd->add_option("--split", a->split, "Logs held out for validation, as val=FRACTION");
  cmd->add_option("--seed", a->options.seed, "Seed of the split and of the per-type sampling")->check(seed_validator());
  cmd->add_option("--threads", a->options.threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  cmd->add_flag("--overwrite", a->options.overwrite, "Replace an existing cache");
  cmd->callback([a] { run_cache(*a); });
}

}  // namespace hoplan::cli

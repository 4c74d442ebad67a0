// hoplan-train: the network's learning stage (host/train/trainer.h). Its own binary, so
// the runtime (`hoplan`) never links libtorch.
#include <malloc.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>

#include "host/cli/commands.h"
#include "host/train/trainer.h"

int main(int argc, char** argv) {
  // Training allocates and frees tensors of ~100 MB every step; glibc serves those with
  // fresh mmaps whose page faults cost more than the network on a VM (measured 5x: see
  // docs/training.md). Keep them on the heap and never trim it, so memory is reused.
  mallopt(M_MMAP_MAX, 0);
  mallopt(M_TRIM_THRESHOLD, -1);
  CLI::App app{"hoplan-train: train the hoplan network on a training cache (hoplan cache) with libtorch"};
  hoplan::train::TrainOptions o;
  bool no_perturbation = false, no_heatmap = false;
  std::string evaluate;
  app.add_option("cache", o.cache, "Training cache (hoplan cache DATASET --out CACHE)")->required();
  app.add_option("--out", o.out_dir, "Run directory: checkpoint.pt, model.safetensors, train.csv, val.csv, loss.png");
  app.add_option("--evaluate", evaluate, "Instead of training: this model on the cache's val split (--val-frames of them)");
  app.add_option("--preset", o.preset, "Network preset: hoplan-r18-small | hoplan-r50");
  app.add_option("--epochs", o.epochs, "Epochs")->check(CLI::Range(1, 100000));
  app.add_option("--batch", o.batch, "Global batch size (split over ranks)")->check(CLI::Range(1, 65536));
  app.add_option("--lr", o.lr, "Adam learning rate")->check(CLI::PositiveNumber);
  app.add_option("--weight-decay", o.weight_decay, "Adam weight decay (L2)")->check(CLI::NonNegativeNumber);
  app.add_option("--milestones", o.milestones, "Fractions of the epochs where the learning rate drops by --gamma")->delimiter(',');
  app.add_option("--gamma", o.gamma, "Learning-rate factor at each milestone");
  app.add_option("--perturb", o.perturb_probability, "Probability of perturbing a sample's ego pose")->check(CLI::Range(0.0, 1.0));
  app.add_flag("--no-perturbation", no_perturbation, "Ablation: no perturbation (paper Table 1)");
  app.add_flag("--no-heatmap", no_heatmap, "Ablation: lambda_hm = 0 (paper Table 1)");
  app.add_option("--lambda-occupancy", o.losses.occupancy, "lambda_occ");
  app.add_option("--imitation-alpha", o.losses.imitation_alpha, "alpha of the imitation loss's weights exp(t / (alpha T))");
  app.add_option("--seed", o.seed, "Seed: initialisation, order, perturbations")->check(hoplan::cli::seed_validator());
  app.add_option("--workers", o.loader_workers, "Loader threads")->check(CLI::Range(1, 1024));
  app.add_option("--threads", o.threads, "Torch threads (0: torch's default)")->check(CLI::Range(0, 1024));
  app.add_option("--checkpoint-minutes", o.checkpoint_minutes, "Minutes between checkpoints")->check(CLI::PositiveNumber);
  app.add_option("--val-frames", o.val_frames, "Validation frames per epoch");
  app.add_option("--max-steps", o.max_steps, "Stop after this many steps in all (0: run every epoch)");
  app.add_option("--train-frames", o.train_frames, "Use only the first N train frames (0: all)");
  app.add_flag("--resume", o.resume, "Continue the run in --out from its checkpoint");
  app.add_flag("--overwrite", o.overwrite, "Start over in an --out that holds a run");
  app.add_flag("--quiet", o.quiet, "No progress lines");
  try {
    app.parse(argc, argv);
    if (!evaluate.empty()) {
      const auto e = hoplan::train::evaluate_model(o.cache, evaluate, o.preset, o.val_frames, o.loader_workers);
      std::printf("%s on %lld val frames of %s\n", evaluate.c_str(), static_cast<long long>(e.frames), o.cache.c_str());
      std::printf("  loss %.4f (imitation %.4f, heatmap %.4f, occupancy %.5f)\n", e.loss, e.imitation, e.heatmap, e.occupancy);
      std::printf("  heatmap peak within 1 m of the expert at 1 s: %.1f %%, within 3 m at 3 s: %.1f %%\n",
                  100 * e.peak_within_1m_at_1s, 100 * e.peak_within_3m_at_3s);
      std::printf("  median error (m) at 1 / 3 / 8 s: heatmap peak %.2f / %.2f / %.2f, trajectory head %.2f / %.2f / %.2f\n",
                  e.peak_median_error_m[0], e.peak_median_error_m[1], e.peak_median_error_m[2], e.trajectory_median_error_m[0],
                  e.trajectory_median_error_m[1], e.trajectory_median_error_m[2]);
      return 0;
    }
    if (o.out_dir.empty()) throw std::invalid_argument("--out is required to train");
    if (no_perturbation) o.perturb_probability = 0.0;
    if (no_heatmap) o.losses.heatmap = 0.0;
    const hoplan::train::TrainResult r = hoplan::train::run_training(o);
    if (r.rank == 0)
      std::printf("%lld steps; loss %.4f -> %.4f; %.1f samples/s over %d rank(s); model: %s/model.safetensors\n",
                  static_cast<long long>(r.steps), r.first_loss, r.last_loss, r.samples_per_s, r.world, o.out_dir.c_str());
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::cerr << "hoplan-train: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}

#!/usr/bin/env bash
# The two extra trainings of the paper's Table 1 (docs/results.md), resumable across
# machines that do not keep their files: the training set and its cache are rebuilt from
# their seeds (byte-identical), and a run's latest checkpoint is kept in the repository
# under models/ablation/<run>/ so that the next machine resumes it.
#   scripts/ablation.sh train base|perturbation|w5   build what is missing, then train (resumes)
#   scripts/ablation.sh save base|perturbation|w5    copy the run's checkpoint, model and curves
#                                                    into models/ablation/<run>/ (w5: models/retrain/) to commit
#   scripts/ablation.sh judge base|perturbation|heatmap|post-solver
#                                                 Table 1's row on judge10, all three challenges
#                                                 (heatmap: the shipped model's tau^; post-solver:
#                                                 the shipped model, the paper's planner)
# HOPLAN_ABLATION_DATA (default /work/data) holds the suite, the cache and the run
# directories; a resume must see the cache at the same path as the run that started it.
set -euo pipefail
cd "$(dirname "$0")/.."
usage="usage: scripts/ablation.sh train|save base|perturbation|w5, or judge base|perturbation|heatmap|post-solver"
action=${1:?$usage}
run=${2:?$usage}
data=${HOPLAN_ABLATION_DATA:-/work/data}

if [ "$action" = judge ]; then
  # Table 1 (docs/results.md): each row on judge10, towns 9201-9204 (never trained or tuned on).
  [ -x build/release/hoplan ] || { cmake --preset release && cmake --build --preset release -j2; }
  suite=$data/judge10
  if [ ! -d "$suite" ]; then
    build/release/hoplan synth --types all --per-type 10 --seed 88 --town-seed 9201 --towns 4 --layout towns \
      --out "$suite" --threads 2
  fi
  paper=(--planner-option tracked_occupancy=0 --planner-option object_check=0 --planner-option follow_leads=0
         --planner-option route_reference=0 --planner-option lane_change_gap=0 --planner-option idm_speed=0 --planner-option speed_choice=0
         --planner-option lateral_choice=0 --planner-option drop_overlapping=0 --planner-option map_check_agents=1)
  # (lateral_choice acts only within the speed choice, and drop_overlapping only on the rules
  # switched off above: both are named so that the paper's planner reads off this line.)
  case "$run" in
    base|perturbation)
      weights=models/ablation/r18-small-$run/model.safetensors
      [ -f "$weights" ] || { echo "ablation.sh: $weights is missing: train and save the $run run first" >&2; exit 1; }
      opts=(--weights "$weights" --planner-option post_solver=0) ;;
    heatmap) opts=(--planner-option post_solver=0) ;;
    post-solver) opts=("${paper[@]}") ;;
    *) echo "ablation.sh: unknown row '$run' (base, perturbation, heatmap, post-solver)" >&2; exit 2 ;;
  esac
  # simulate resumes a run directory, so an interrupted row picks up where it stopped.
  exec build/release/hoplan simulate --planner hoplan --model hoplan-r18-small "${opts[@]}" --scenarios "$suite" \
    --out "$data/table1-$run" --challenge all --workers 2
fi
# The training set of Table 1's runs is the world of 2026-12-17 (rebuild it with that
# commit's binary); `w5` is the shipped model's recipe on today's world (commit db4a10e
# and after), in its own training set, kept under models/retrain/.
name=r18-small-$run
train_set=train
keep=models/ablation/$name
case "$run" in
  base) flags=(--no-perturbation --no-heatmap) ;;
  perturbation) flags=(--no-heatmap) ;;
  w5) flags=(); train_set=train-w5; keep=models/retrain/$name ;;
  *) echo "ablation.sh: unknown run '$run' (base, perturbation, w5)" >&2; exit 2 ;;
esac
dir=$data/runs/$name

if [ "$action" = save ]; then
  [ -f "$dir/checkpoint.pt" ] || { echo "ablation.sh: $dir has no checkpoint" >&2; exit 1; }
  mkdir -p "$keep"
  for f in checkpoint.pt model.safetensors options.json train.csv val.csv loss.png; do
    [ -f "$dir/$f" ] && cp "$dir/$f" "$keep/$f.tmp" && mv "$keep/$f.tmp" "$keep/$f"
  done
  echo "saved $dir into $keep ($(tail -1 "$keep/train.csv" | cut -d, -f1-2))"
  exit 0
fi
[ "$action" = train ] || { echo "ablation.sh: unknown action '$action' (train, save)" >&2; exit 2; }

[ -x build/release/hoplan-train ] || { cmake --preset release && cmake --build --preset release -j2; }
mkdir -p "$data/runs"
if [ ! -d "$data/$train_set" ]; then
  build/release/hoplan synth --types all --per-type 40 --seed 1 --town-seed 100 --towns 20 --layout towns \
    --out "$data/$train_set" --threads 2
fi
if [ ! -f "$data/$train_set.cache" ]; then
  build/release/hoplan cache "$data/$train_set" --out "$data/$train_set.cache" --every 5 --split val=0.1 --seed 1 --threads 2
fi
resume=()
if [ -f "$dir/checkpoint.pt" ]; then
  resume=(--resume)
elif [ -f "$keep/checkpoint.pt" ]; then
  mkdir -p "$dir"
  for f in checkpoint.pt model.safetensors options.json train.csv val.csv; do
    [ -f "$keep/$f" ] && cp "$keep/$f" "$dir/$f"
  done
  resume=(--resume)
fi
exec build/release/hoplan-train "$data/$train_set.cache" --out "$dir" --preset hoplan-r18-small --epochs 4 --batch 32 --seed 1 \
  "${flags[@]}" --threads 2 --workers 2 --checkpoint-minutes 8 --val-frames 512 "${resume[@]}"

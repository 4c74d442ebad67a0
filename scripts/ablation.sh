#!/usr/bin/env bash
# The two extra trainings of the paper's Table 1 (docs/results.md), resumable across
# machines that do not keep their files: the training set and its cache are rebuilt from
# their seeds (byte-identical), and a run's latest checkpoint is kept in the repository
# under models/ablation/<run>/ so that the next machine resumes it.
#   scripts/ablation.sh train RUN    build what is missing, then train (resumes)
#   scripts/ablation.sh save RUN     copy the run's checkpoint, model and curves into
#                                    models/ablation/r18-small-RUN/ (w5: models/retrain/) to commit;
#                                    a finished run's checkpoint is then deleted there, not committed
#     RUN: base | perturbation (the world of 2026-12-17's training set), w5 (the shipped
#     recipe on today's world: the shipped model since 2026-12-24), base-w5 | perturbation-w5
#     (Table 1's two extra trainings on today's world)
#   scripts/ablation.sh judge ROW    Table 1's row, all three challenges
#     ROW: base | perturbation | heatmap | post-solver on the world of 2026-12-17's judge10
#     (heatmap: that world's model's tau^; post-solver: the paper's planner on it), or the
#     same four with -w5 on today's judge10 (w5-judge10) with today's models
# HOPLAN_ABLATION_DATA (default /work/data) holds the suites, the caches and the run
# directories; a resume must see the cache at the same path as the run that started it.
# HOPLAN_BIN (default build/release) is where hoplan and hoplan-train are taken from: a
# copy of them keeps a long run on one binary while the tree is rebuilt.
set -euo pipefail
cd "$(dirname "$0")/.."
usage="usage: scripts/ablation.sh train|save base|perturbation|w5|base-w5|perturbation-w5, or judge base|perturbation|heatmap|post-solver[-w5]"
action=${1:?$usage}
run=${2:?$usage}
data=${HOPLAN_ABLATION_DATA:-/work/data}
bin=${HOPLAN_BIN:-build/release}

if [ "$action" = judge ]; then
  # Table 1 (docs/results.md): each row on judge10, towns 9201-9204 (never trained or tuned on).
  # The world of 2026-12-17's judge10 is written by that commit's binary (e800b88 or
  # before); today's, w5-judge10, by today's.
  [ -x "$bin/hoplan" ] || { cmake --preset release && cmake --build --preset release -j2; }
  suite=$data/judge10
  world=${run%-w5}
  previous=models/previous/hoplan-r18-small-20261217.safetensors
  shipped=()
  if [ "$world" != "$run" ]; then
    suite=$data/w5-judge10
  else
    # That world's rows with that world's model: the one shipped until 2026-12-24.
    shipped=(--weights "$previous")
  fi
  if [ ! -d "$suite" ]; then
    "$bin/hoplan" synth --types all --per-type 10 --seed 88 --town-seed 9201 --towns 4 --layout towns \
      --out "$suite" --threads 2
  fi
  paper=(--planner-option tracked_occupancy=0 --planner-option object_check=0 --planner-option follow_leads=0
         --planner-option route_reference=0 --planner-option lane_change_gap=0 --planner-option idm_speed=0 --planner-option speed_choice=0
         --planner-option lateral_choice=0 --planner-option drop_overlapping=0 --planner-option map_check_agents=1)
  # (lateral_choice acts only within the speed choice, and drop_overlapping only on the rules
  # switched off above: both are named so that the paper's planner reads off this line.)
  case "$world" in
    base|perturbation)
      weights=models/ablation/r18-small-$run/model.safetensors
      [ -f "$weights" ] || { echo "ablation.sh: $weights is missing: train and save the $run run first" >&2; exit 1; }
      opts=(--weights "$weights" --planner-option post_solver=0) ;;
    heatmap) opts=("${shipped[@]}" --planner-option post_solver=0) ;;
    post-solver) opts=("${shipped[@]}" "${paper[@]}") ;;
    *) echo "ablation.sh: unknown row '$run' (base, perturbation, heatmap, post-solver, each also with -w5)" >&2; exit 2 ;;
  esac
  # simulate resumes a run directory, so an interrupted row picks up where it stopped.
  exec "$bin/hoplan" simulate --planner hoplan --model hoplan-r18-small "${opts[@]}" --scenarios "$suite" \
    --out "$data/table1-$run" --challenge all --workers 2
fi
# The training set of Table 1's runs is the world of 2026-12-17 (rebuild it with that
# commit's binary); `w5` is the shipped model's recipe on today's world (commit db4a10e
# and after), in its own training set, kept under models/retrain/; base-w5 and
# perturbation-w5 are Table 1's two extra trainings on that training set.
name=r18-small-$run
train_set=train
keep=models/ablation/$name
case "$run" in
  base) flags=(--no-perturbation --no-heatmap) ;;
  perturbation) flags=(--no-heatmap) ;;
  w5) flags=(); train_set=train-w5; keep=models/retrain/$name ;;
  base-w5) flags=(--no-perturbation --no-heatmap); train_set=train-w5 ;;
  perturbation-w5) flags=(--no-heatmap); train_set=train-w5 ;;
  *) echo "ablation.sh: unknown run '$run' (base, perturbation, w5, base-w5, perturbation-w5)" >&2; exit 2 ;;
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

[ -x "$bin/hoplan-train" ] || { cmake --preset release && cmake --build --preset release -j2; }
mkdir -p "$data/runs"
if [ ! -d "$data/$train_set" ]; then
  "$bin/hoplan" synth --types all --per-type 40 --seed 1 --town-seed 100 --towns 20 --layout towns \
    --out "$data/$train_set" --threads 2
fi
if [ ! -f "$data/$train_set.cache" ]; then
  "$bin/hoplan" cache "$data/$train_set" --out "$data/$train_set.cache" --every 5 --split val=0.1 --seed 1 --threads 2
fi
if [ ! -f "$dir/checkpoint.pt" ] && [ ! -f "$keep/checkpoint.pt" ] && [ -f "$keep/model.safetensors" ]; then
  # A finished run keeps its model and curves, not its checkpoint (the repository's size).
  echo "ablation.sh: $run is finished ($keep/model.safetensors); delete that model to train it again" >&2
  exit 1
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
exec "$bin/hoplan-train" "$data/$train_set.cache" --out "$dir" --preset hoplan-r18-small --epochs 4 --batch 32 --seed 1 \
  "${flags[@]}" --threads 2 --workers 2 --checkpoint-minutes 8 --val-frames 512 "${resume[@]}"

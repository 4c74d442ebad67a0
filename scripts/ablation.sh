#!/usr/bin/env bash
# The two extra trainings of the paper's Table 1 (docs/results.md), resumable across
# machines that do not keep their files: the training set and its cache are rebuilt from
# their seeds (byte-identical), and a run's latest checkpoint is kept in the repository
# under models/ablation/<run>/ so that the next machine resumes it.
#   scripts/ablation.sh train base|perturbation   build what is missing, then train (resumes)
#   scripts/ablation.sh save base|perturbation    copy the run's checkpoint, model and curves
#                                                 into models/ablation/<run>/ (to commit)
# HOPLAN_ABLATION_DATA (default /work/data) holds the suite, the cache and the run
# directories; a resume must see the cache at the same path as the run that started it.
set -euo pipefail
cd "$(dirname "$0")/.."
action=${1:?usage: scripts/ablation.sh train|save base|perturbation}
run=${2:?usage: scripts/ablation.sh train|save base|perturbation}
data=${HOPLAN_ABLATION_DATA:-/work/data}
case "$run" in
  base) flags=(--no-perturbation --no-heatmap) ;;
  perturbation) flags=(--no-heatmap) ;;
  *) echo "ablation.sh: unknown run '$run' (base, perturbation)" >&2; exit 2 ;;
esac
name=r18-small-$run
keep=models/ablation/$name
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
if [ ! -d "$data/train" ]; then
  build/release/hoplan synth --types all --per-type 40 --seed 1 --town-seed 100 --towns 20 --layout towns \
    --out "$data/train" --threads 2
fi
if [ ! -f "$data/train.cache" ]; then
  build/release/hoplan cache "$data/train" --out "$data/train.cache" --every 5 --split val=0.1 --seed 1 --threads 2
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
exec build/release/hoplan-train "$data/train.cache" --out "$dir" --preset hoplan-r18-small --epochs 4 --batch 32 --seed 1 \
  "${flags[@]}" --threads 2 --workers 2 --checkpoint-minutes 8 --val-frames 512 "${resume[@]}"

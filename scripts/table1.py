#!/usr/bin/env python3
"""Table 1's rows (docs/results.md) from hoplan simulate run directories.

  scripts/table1.py NAME=RUN_DIR [NAME=RUN_DIR ...]

Each run directory holds the three challenges' tables (<challenge>_<planner>.csv, as
`hoplan simulate --challenge all` writes them); prints one markdown row per run: OLS,
CLS-NR, CLS-R (x100) and their mean (the final score, as the challenge ranked entries),
then CLS-NR's metrics (the scenario means, x100).
"""
import csv
import glob
import os
import sys

CHALLENGES = ["open_loop_boxes", "closed_loop_nonreactive_agents", "closed_loop_reactive_agents"]
METRICS = [("no_ego_at_fault_collisions", "no at-fault collision"), ("drivable_area_compliance", "drivable"),
           ("driving_direction_compliance", "direction"), ("ego_is_making_progress", "making progress"),
           ("time_to_collision_within_bound", "TTC"), ("speed_limit_compliance", "speed limit"),
           ("ego_is_comfortable", "comfortable"), ("ego_progress_along_expert_route", "progress")]


def final_row(run, challenge):
    files = glob.glob(os.path.join(run, challenge + "_*.csv"))
    if len(files) != 1:
        sys.exit(f"table1.py: {run}: expected one {challenge}_<planner>.csv, found {len(files)}")
    with open(files[0], newline="") as f:
        rows = list(csv.DictReader(f))
    finals = [r for r in rows if r["scenario_type"] == "final_score"]
    scenarios = [r for r in rows if r["token"]]
    if not finals:
        sys.exit(f"table1.py: {files[0]}: no final_score row")
    return finals[0], len(scenarios)


def main(argv):
    if not argv:
        sys.exit(__doc__)
    print("| row | n | final | OLS | CLS-NR | CLS-R | " + " | ".join(name for _, name in METRICS) + " |")
    print("|---|---|---|---|---|---|" + "---|" * len(METRICS))
    for arg in argv:
        name, sep, run = arg.partition("=")
        if not sep:
            sys.exit(f"table1.py: '{arg}' is not NAME=RUN_DIR")
        rows = {c: final_row(run, c) for c in CHALLENGES}
        n = {c: rows[c][1] for c in CHALLENGES}
        values = [100 * float(rows[c][0]["score"]) for c in CHALLENGES]
        scores = [f"{sum(values) / len(values):.2f}"] + [f"{v:.2f}" for v in values]
        nr = rows["closed_loop_nonreactive_agents"][0]
        metrics = [f"{100 * float(nr[k]):.1f}" if nr.get(k) else "-" for k, _ in METRICS]
        print(f"| {name} | {'/'.join(str(n[c]) for c in CHALLENGES)} | " + " | ".join(scores + metrics) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])

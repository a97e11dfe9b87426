#!/usr/bin/env python3
"""Markdown table of the medians of the wbc-dynamics criterion benchmarks.

Usage: criterion-medians.py [--baseline NAME]... [CRITERION_DIR]
  CRITERION_DIR is the `criterion` folder of the cargo target directory that
  `cargo bench -p wbc-dynamics` used (default: target/criterion, or
  $CARGO_TARGET_DIR/criterion when that is set). Prints one row per function, full and
  reduced model side by side, from each benchmark's NAME/estimates.json: `new` (the last
  run) unless baselines are given. With several baselines (runs saved with
  `cargo bench -p wbc-dynamics -- --save-baseline NAME`) each cell is the lowest of their
  medians: on a shared machine other processes only ever add time.
"""
import argparse
import json
import os
import pathlib
import sys

GROUPS = [("full_32", "full (32 joints) µs"), ("reduced_23", "reduced (23 joints) µs")]
# The order of benches/algorithms.rs; functions not listed here follow alphabetically.
ORDER = [
    "forward_kinematics", "forward_kinematics_velocity", "crba", "rnea", "nonlinear_effects",
    "generalized_gravity", "ccrba", "centroidal_momentum_bias", "com_jacobian", "frame_jacobian_l_sole",
    "forward_dynamics",
]


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", action="append", default=[], metavar="NAME")
    parser.add_argument("criterion_dir", nargs="?")
    args = parser.parse_args()
    if args.criterion_dir:
        root = pathlib.Path(args.criterion_dir)
    else:
        target = os.environ.get("CARGO_TARGET_DIR", str(pathlib.Path(__file__).resolve().parents[2] / "target"))
        root = pathlib.Path(target) / "criterion"
    baselines = args.baseline or ["new"]
    medians = {}
    for group, _ in GROUPS:
        for baseline in baselines:
            found = sorted((root / group).glob(f"*/{baseline}/estimates.json"))
            if not found:
                save = "" if baseline == "new" else f" -- --save-baseline {baseline}"
                sys.exit(f"criterion-medians.py: no */{baseline}/estimates.json under {root / group}; "
                         f"run `cargo bench -p wbc-dynamics{save}` first")
            for est in found:
                median_us = json.loads(est.read_text())["median"]["point_estimate"] / 1e3
                cell = medians.setdefault(est.parent.parent.name, {})
                cell[group] = min(cell.get(group, median_us), median_us)
    print("| function | " + " | ".join(title for _, title in GROUPS) + " |")
    print("|---|" + "---:|" * len(GROUPS))
    rank = {name: k for k, name in enumerate(ORDER)}
    for name, by_group in sorted(medians.items(), key=lambda kv: (rank.get(kv[0], len(ORDER)), kv[0])):
        cells = [f"{by_group[g]:.3f}" if g in by_group else "–" for g, _ in GROUPS]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()

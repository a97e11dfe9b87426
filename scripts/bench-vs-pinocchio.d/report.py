#!/usr/bin/env python3
"""Table of wbc time / Pinocchio time per algorithm, from the JSON lines of both harnesses.

Usage: report.py OUT_PREFIX ROUND_DIR
  Reads ROUND_DIR/wbc-*.jsonl and ROUND_DIR/pin-*.jsonl (one file per round), prints the
  table and writes OUT_PREFIX.json and OUT_PREFIX.md. Exits 1 when the two sides disagree
  on an algorithm's check value, i.e. they did not compute the same quantity.

Per side and algorithm the figure is the lowest of the rounds' medians: on a shared
machine the other processes only ever add time, so the least disturbed round is the best
estimate of each library's own cost.
"""
import json
import pathlib
import sys

# (row name, what wbc runs, what Pinocchio runs). The names are the "algo" keys of both
# harnesses; docs/benchmarks.md explains each pairing.
ROWS = [
    ("fk", "forward_kinematics_placements(q)", "forwardKinematics(q)"),
    ("jacobians_all", "joint_jacobians(q) (the world motion subspaces)", "computeJointJacobians(q)"),
    ("fk_v", "forward_kinematics_velocity(q, v)", "forwardKinematics(q, v)"),
    ("crba", "crba(q) (both triangles)", "crba(q, WORLD) (upper triangle)"),
    ("crba_local", "crba(q) (both triangles)", "crba(q, LOCAL) (upper triangle)"),
    ("rnea", "rnea(q, v, a)", "rnea(q, v, a)"),
    ("nle", "nonlinear_effects(q, v)", "nonLinearEffects(q, v)"),
    ("gravity", "generalized_gravity(q)", "computeGeneralizedGravity(q)"),
    ("ccrba", "forward_kinematics(q) + ccrba_from_kinematics(v)", "ccrba(q, v)"),
    ("centroidal_bias", "ccrba + centroidal_momentum_bias", "dccrba(q, v) + dAg·v"),
    ("centroidal_bias_noag", "forward_kinematics_velocity + world_inertias + centroidal_momentum_bias",
     "computeCentroidalMomentumTimeVariation(q, v, 0)"),
    ("com_jacobian", "joint_jacobians + com_jacobian", "jacobianCenterOfMass(q, false)"),
    ("frame_jacobian", "frame_jacobian(l_sole), kinematics given", "getFrameJacobian(l_sole, LWA), kinematics given"),
    ("aba", "forward_dynamics (one kinematics pass + CRBA + NLE + tree-sparse LᵀL)", "aba(q, v, tau)"),
    ("fd_cholesky", "forward_dynamics (one kinematics pass + CRBA + NLE + tree-sparse LᵀL)", "crba + nonLinearEffects + tree-sparse Cholesky"),
]


def load(paths):
    """algo -> {"ns": [per-round medians], "min_ns": [...], "check": [...]}, and the header."""
    algos, header = {}, None
    for path in paths:
        for number, line in enumerate(path.read_text().splitlines(), 1):
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as e:
                sys.exit(f"{path}:{number}: not a JSON line ({e}): {line[:80]}")
            if "algo" not in rec:
                header = rec
                continue
            slot = algos.setdefault(rec["algo"], {"ns": [], "min_ns": [], "check": []})
            for key in slot:
                slot[key].append(float(rec[key]))
    return algos, header


def same(a, b):
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    out, rounds = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    wbc_files = sorted(rounds.glob("wbc-*.jsonl"))
    pin_files = sorted(rounds.glob("pin-*.jsonl"))
    if not wbc_files or not pin_files:
        sys.exit(f"report.py: no wbc-*.jsonl or pin-*.jsonl in {rounds}")
    wbc, wbc_head = load(wbc_files)
    pin, pin_head = load(pin_files)

    rows, mismatches = [], []
    for name, wbc_what, pin_what in ROWS:
        if name not in wbc or name not in pin:
            sys.exit(f"report.py: algorithm `{name}` missing from the {'wbc' if name not in wbc else 'Pinocchio'} output")
        w, p = wbc[name], pin[name]
        w_ns, p_ns = min(w["ns"]), min(p["ns"])
        ok = same(w["check"][0], p["check"][0])
        if not ok:
            mismatches.append(f"{name}: wbc check {w['check'][0]!r}, Pinocchio check {p['check'][0]!r}")
        rows.append({
            "algo": name,
            "wbc": wbc_what,
            "pinocchio": pin_what,
            "wbc_us": w_ns / 1e3,
            "pinocchio_us": p_ns / 1e3,
            "ratio": w_ns / p_ns,
            "wbc_round_medians_us": [x / 1e3 for x in w["ns"]],
            "pinocchio_round_medians_us": [x / 1e3 for x in p["ns"]],
            "check_wbc": w["check"][0],
            "check_pinocchio": p["check"][0],
            "same_result": ok,
        })

    width = max(len(r["algo"]) for r in rows)
    lines = [f"{'algorithm':<{width}}  {'wbc µs':>8}  {'Pinocchio µs':>12}  {'ratio':>6}  result"]
    for r in rows:
        lines.append(
            f"{r['algo']:<{width}}  {r['wbc_us']:8.2f}  {r['pinocchio_us']:12.2f}  {r['ratio']:6.2f}  "
            + ("same" if r["same_result"] else "DIFFERENT")
        )
    print("\n".join(lines))

    md = [
        "| algorithm | wbc | Pinocchio | wbc µs | Pinocchio µs | ratio | same result |",
        "|---|---|---|---:|---:|---:|---|",
    ]
    for r in rows:
        md.append(
            f"| {r['algo']} | {r['wbc']} | {r['pinocchio']} | {r['wbc_us']:.2f} | {r['pinocchio_us']:.2f} "
            f"| {r['ratio']:.2f} | {'yes' if r['same_result'] else '**no**'} |"
        )
    out.with_suffix(".md").write_text("\n".join(md) + "\n")
    out.with_suffix(".json").write_text(
        json.dumps({"wbc": wbc_head, "pinocchio": pin_head, "rounds": len(wbc_files), "rows": rows}, indent=2) + "\n"
    )
    if mismatches:
        print("\nthe two sides computed different results:\n  " + "\n  ".join(mismatches), file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The structure of packed swarms, from runs' final states.

    python3 tools/packed_structure.py RUN_DIR [RUN_DIR ...]

Each RUN_DIR holds a run's `final_state.csv` and `config.toml` (every
directory under `results/*/runs/` does). Per run it prints:

* `nn`: the median nearest-neighbour distance over dbar;
* `mu_p`: the packing density `n dbar^3 / (2 max_i |p_i - b| + dbar)^3`
  (docs/metrics.md);
* `mu_p_at_dbar`: the same after scaling the swarm about its barycentre
  until its median nearest-neighbour distance is dbar: the density of the
  arrangement itself, without the compression of its contacts;
* `at_dbar_vs_opt`: `mu_p_at_dbar / mu_p_opt - 1` (`mu_p_opt` from the
  run's `summary.json`);
* `balance`: over the agents whose far pull or local push exceeds 0.1,
  the median and 90th percentile of |net force| / the larger of the two:
  how closely the far field (`far_field_norm = saturated`) and the local
  pair terms (eqs. 6-7, pairs within r_cl) balance at the end. A last
  line gives them over the agents of all the runs together;
* `moment`: the second moment `sum_i |p_i - b|^2 / (n nn^2)`, the
  arrangement's spread at unit neighbour distance (what a pull towards
  the swarm makes small, where eq. 19 wants its largest radius small).

The far-field weight is the `saturated`, `shell` or `shell-floor` rule of
crates/control/src/problem.rs and crates/control/src/shell.rs (`RHO2_CAP`,
`DEPTH_KAPPA_SLOPE`, `DEPTH_KAPPA_FAR0`, `SHELL_STEP`, `SHELL_POWER`,
`EASE_POWER` below must match them); runs of another rule are refused. Used by
docs/decisions.md ("A saturating pull", "A round surface").
"""

import csv
import json
import math
import statistics
import sys
import tomllib
from pathlib import Path

RHO2_CAP = 2.5
DEPTH_KAPPA_SLOPE = 1.3
DEPTH_KAPPA_FAR0 = 16.0
SHELL_STEP = 0.1
SHELL_POWER = 3
EASE_POWER = 3
RULES = ("saturated", "shell", "shell-floor")
SHELLS = ("shell", "shell-floor")


def load(run):
    cfg = tomllib.loads((run / "config.toml").read_text())
    with open(run / "final_state.csv", newline="") as f:
        pts = [(float(r["px"]), float(r["py"]), float(r["pz"])) for r in csv.DictReader(f)]
    return cfg, pts


def sub(a, b):
    return [x - y for x, y in zip(a, b)]


def norm(v):
    return math.sqrt(sum(x * x for x in v))


def far_weight(p, far, cfg):
    """w_i of `saturated`, or the far-set part of `shell` / `shell-floor`."""
    dbar, c = cfg["dbar"], cfg["far_field_gain"]
    k = len(far)
    centre = [sum(q[m] for q in far) / k for m in range(3)]
    scatter = sum(norm(sub(q, centre)) ** 2 for q in far)
    if scatter <= 0.0:
        return c * dbar * dbar / sum(norm(sub(q, p)) ** 2 for q in far)
    rho2 = k * norm(sub(p, centre)) ** 2 / scatter
    kappa = DEPTH_KAPPA_SLOPE * max((k / DEPTH_KAPPA_FAR0) ** (1 / 3) - 1.0, 0.0)
    if cfg["far_field_norm"] in SHELLS:
        kappa = 0.0
    floor = k * dbar * dbar if cfg["far_field_norm"] == "shell-floor" else 0.0
    return c * dbar * dbar * (kappa + min(rho2, RHO2_CAP) ** 2) / max(scatter, floor)


def tighter_than_contact(far, dbar):
    """True when the far set's scatter about its centroid is below |F| dbar^2."""
    k = len(far)
    centre = [sum(q[m] for q in far) / k for m in range(3)]
    return sum(norm(sub(q, centre)) ** 2 for q in far) < k * dbar * dbar


def radius_ratios(pts):
    """|p_i - b| / r_med for every agent (1 when r_med is 0)."""
    n = len(pts)
    b = [sum(p[m] for p in pts) / n for m in range(3)]
    radii = [norm(sub(p, b)) for p in pts]
    r_med = sorted(radii)[n // 2]
    if r_med <= 0.0:
        return [1.0] * n
    return [r / r_med for r in radii]


def shell_factor(ratio, eased):
    """sigma_i: 1 + (u_i / SHELL_STEP)^SHELL_POWER, or `shell-floor`'s easing."""
    if eased and ratio < 1.0:
        return max(0.0, ratio) ** EASE_POWER
    return 1.0 + (max(0.0, ratio - 1.0) / SHELL_STEP) ** SHELL_POWER


def forces(i, pts, cfg, ratios):
    """(far pull, local push) on agent i: gradients of its cost terms."""
    dbar, dlow, r_cl = cfg["dbar"], cfg["dlow"], cfg["r_cl"]
    p = pts[i]
    local, far_sum, far = [0.0] * 3, [0.0] * 3, []
    for j, q in enumerate(pts):
        if j == i:
            continue
        r = sub(p, q)
        d = norm(r)
        e = d - dbar
        if d <= r_cl:
            if d >= dbar:
                dv = e
            else:
                g = (dbar - dlow) ** 2 / (d - dlow) ** 2
                dg = -2 * (dbar - dlow) ** 2 / (d - dlow) ** 3
                dv = g * e + 0.5 * dg * e * e
            local = [a + dv * x / d for a, x in zip(local, r)]
        else:
            far.append(q)
            far_sum = [a + e * x / d for a, x in zip(far_sum, r)]
    if not far:
        return [0.0] * 3, local
    w = far_weight(p, far, cfg)
    if cfg["far_field_norm"] in SHELLS:
        eased = cfg["far_field_norm"] == "shell-floor" and tighter_than_contact(far, dbar)
        w *= shell_factor(ratios[i], eased)
    return [w * x for x in far_sum], local


def structure(run):
    cfg, pts = load(run)
    if cfg.get("far_field_norm") not in RULES:
        raise ValueError(f"far_field_norm is {cfg.get('far_field_norm')!r}, not one of {RULES}")
    n, dbar = len(pts), cfg["dbar"]
    ratios = radius_ratios(pts)
    b = [sum(p[m] for p in pts) / n for m in range(3)]
    radius = max(norm(sub(p, b)) for p in pts)
    nn = statistics.median(
        min(norm(sub(p, q)) for j, q in enumerate(pts) if j != i) for i, p in enumerate(pts)
    )
    density = lambda r: n * dbar**3 / (2 * r + dbar) ** 3
    rel = []
    for i in range(n):
        f, l = forces(i, pts, cfg, ratios)
        big = max(norm(f), norm(l))
        if big > 0.1:
            rel.append(norm([x + y for x, y in zip(f, l)]) / big)
    return {
        "nn": nn / dbar,
        "mu_p": density(radius),
        "mu_p_at_dbar": density(radius * dbar / nn),
        "opt": json.loads((run / "summary.json").read_text())["mu_p_opt"],
        "rel": rel,
        "moment": sum(norm(sub(p, b)) ** 2 for p in pts) / (n * nn * nn),
    }


def median_p90(rel):
    rel = sorted(rel)
    if not rel:
        return float("nan"), float("nan")
    return rel[len(rel) // 2], rel[int(len(rel) * 0.9)]


def main(args):
    if not args:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    rows = []
    for a in args:
        try:
            rows.append((Path(a).name, structure(Path(a))))
        except (OSError, KeyError, ValueError) as e:
            print(f"error: {a}: {e}", file=sys.stderr)
            return 2
    print("run,nn_over_dbar,mu_p,mu_p_at_dbar,at_dbar_vs_opt,balance_median,balance_p90,moment")
    for name, s in rows:
        med, p90 = median_p90(s["rel"])
        vs = s["mu_p_at_dbar"] / s["opt"] - 1
        print(f"{name},{s['nn']:.4f},{s['mu_p']:.4f},{s['mu_p_at_dbar']:.4f},{vs:.4f},{med:.4f},{p90:.4f},{s['moment']:.4f}")
    pooled = [r for _, s in rows for r in s["rel"]]
    med, p90 = median_p90(pooled)
    print(f"all,,,,,{med:.4f},{p90:.4f},")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/usr/bin/env python3
"""Issue 26, item 3: how far reruns of one seed land apart, and what pairing by seed buys.

    python3 compare.py reruns A B          two experiment folders of one preset and seeds
    python3 compare.py pairing DIR DELTA   one experiment folder; DELTA: the seed's difference
                                           in points (switch 4.6, door 1.6)

A run's figure is garla's headline one (experiment/src/report.rs): its mean smoothed success,
the mean over its episodes of the success rate over the last 200 episodes, in points. Only
finished runs (a summary.json) count. An experiment folder is read from its per-run folders
(runs/<agent>-seed<k>/episodes.csv) or, for a committed one, from its episodes.csv.
"""
import csv
import math
import sys
from pathlib import Path

from scipy import stats

WINDOW = 200
Z = stats.norm.ppf(0.975) + stats.norm.ppf(0.8)


def mean_smoothed(successes):
    total, acc = 0, 0.0
    for i, s in enumerate(successes):
        total += s
        if i >= WINDOW:
            total -= successes[i - WINDOW]
        acc += total / min(i + 1, WINDOW)
    return 100.0 * acc / len(successes)


def runs(folder):
    """{(agent, seed index): mean smoothed success} of the folder's finished runs."""
    folder = Path(folder)
    out = {}
    run_dirs = sorted((folder / "runs").glob("*-seed*")) if (folder / "runs").is_dir() else []
    for run in run_dirs:
        if not (run / "summary.json").exists():
            continue
        agent, seed = run.name.rsplit("-seed", 1)
        with open(run / "episodes.csv") as f:
            successes = [int(r["success"]) for r in csv.DictReader(f)]
        out[(agent, int(seed))] = mean_smoothed(successes)
    if not out and (folder / "episodes.csv").exists():
        by_run = {}
        with open(folder / "episodes.csv") as f:
            for r in csv.DictReader(f):
                by_run.setdefault((r["agent"], int(r["seed"])), []).append(int(r["success"]))
        out = {k: mean_smoothed(v) for k, v in by_run.items()}
    return out


def sd(values):
    return stats.tstd(values) if len(values) > 1 else float("nan")


def seeds_for_power(delta, spread):
    """Seeds a two-sided t-test at alpha 0.05 needs for 80 % power (normal approximation
    with Guenther's correction, as garla_support::stats::seeds_for_power)."""
    if not (spread > 0 and delta):
        return float("nan")
    return max(2, math.ceil((Z * spread / delta) ** 2 + stats.norm.ppf(0.975) ** 2 / 2))


def t_interval(values):
    n = len(values)
    m = sum(values) / n
    half = stats.t.ppf(0.975, n - 1) * sd(values) / math.sqrt(n)
    return m, m - half, m + half


def reruns(a, b):
    ra, rb = runs(a), runs(b)
    keys = sorted(set(ra) & set(rb))
    print(f"| run | first | second | difference |\n|---|---|---|---|")
    diffs = []
    for k in keys:
        d = ra[k] - rb[k]
        diffs.append(d)
        print(f"| {k[0]} seed {k[1]} | {ra[k]:.1f} | {rb[k]:.1f} | {d:+.1f} |")
    if len(diffs) > 1:
        m, lo, hi = t_interval(diffs)
        within = sd(diffs) / math.sqrt(2)
        between = sd([ra[k] for k in keys] + [rb[k] for k in keys])
        print(f"\n{len(diffs)} seeds: rerun differences mean {m:+.1f} [{lo:+.1f}, {hi:+.1f}] "
              f"(95 % t), sd {sd(diffs):.1f}; sd of one run about its seed's mean "
              f"{within:.1f} points; sd over all {2 * len(keys)} runs {between:.1f}")


def pairing(folder, delta):
    r = runs(folder)
    agents = sorted({a for a, _ in r})
    print(f"| pair | seeds | correlation | sd of paired differences | sd unpaired "
          f"(√(sd₁² + sd₂²)) | mean difference, 95 % t | seeds for 80 % power at "
          f"{delta:+.1f}: paired | unpaired (each) |\n|---|---|---|---|---|---|---|---|")
    for i, x in enumerate(agents):
        for y in agents[i + 1:]:
            seeds = sorted({s for a, s in r if a == x} & {s for a, s in r if a == y})
            if len(seeds) < 3:
                continue
            xs = [r[(x, s)] for s in seeds]
            ys = [r[(y, s)] for s in seeds]
            diffs = [p - q for p, q in zip(xs, ys)]
            corr = stats.pearsonr(xs, ys)[0]
            paired, unpaired = sd(diffs), math.sqrt(sd(xs) ** 2 + sd(ys) ** 2)
            m, lo, hi = t_interval(diffs)
            print(f"| {x} − {y} | {len(seeds)} | {corr:+.2f} | {paired:.1f} | {unpaired:.1f} "
                  f"| {m:+.1f} [{lo:+.1f}, {hi:+.1f}] | {seeds_for_power(delta, paired)} "
                  f"| {seeds_for_power(delta, unpaired)} |")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "reruns":
        reruns(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 4 and sys.argv[1] == "pairing":
        pairing(sys.argv[2], float(sys.argv[3]))
    else:
        sys.exit(__doc__)

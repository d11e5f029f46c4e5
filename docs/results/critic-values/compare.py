"""Compares the two critic-switch experiments of docs/results/critic-values.md, paired by seed.

Run it from the repository's root after both experiments and their audits:

    python3 docs/results/critic-values/compare.py docs/results/critic-values

It reads, for each of `seed` (the seed's TD3) and `clip` (`target_clip = [0, 1]`) and each
seed s, `<variant>/garla-seed<s>/{episodes.csv,weights.csv,audit.json,audit-policy-noise-0.json}` and prints one row per
measure: each variant's per-seed values, and clip − seed with its paired 95 % t-interval.
Needs scipy (`python3 -m pip install scipy`) for the t quantile.
"""

import csv
import json
import math
import statistics
import sys
from pathlib import Path

from scipy.stats import t as student_t


def run_measures(folder: Path) -> dict:
    episodes = list(csv.DictReader(open(folder / "episodes.csv")))
    weights = list(csv.DictReader(open(folder / "weights.csv")))
    audit = json.load(open(folder / "audit.json"))
    unsmoothed = json.load(open(folder / "audit-policy-noise-0.json"))
    last = len(episodes) - 250
    late = [w for w in weights if int(w["episode"]) > last]
    stored, targets = audit["stored"], audit["targets"]
    return {
        "successes (all episodes)": sum(int(e["success"]) for e in episodes),
        "success rate, last 250 episodes": statistics.mean(int(e["success"]) for e in episodes[last:]),
        "t_D median, all trainings": statistics.median(float(w["threshold"]) for w in weights),
        "t_D median, last 250 episodes": statistics.median(float(w["threshold"]) for w in late),
        "weight_mean, all trainings": statistics.mean(float(w["weight_mean"]) for w in weights),
        "weight_mean, last 250 episodes": statistics.mean(float(w["weight_mean"]) for w in late),
        "critic_agreement, all trainings": statistics.mean(float(w["critic_agreement"]) for w in weights),
        "critic_agreement, last 250 episodes": statistics.mean(float(w["critic_agreement"]) for w in late),
        "audit: success bias (min Q - return)": stored["success_bias"],
        "audit: bias per step to the end": stored["success_bias_per_step"],
        "audit: share of stored Q < 0": stored["share_below_zero"],
        "audit: share of stored Q > 1": stored["share_above_one"],
        "audit: first-state min Q": stored["first_state_q_min"],
        "audit: first-state return": stored["first_state_return"],
        "audit: failure min Q": stored["failure_q_min"],
        "audit: clipped double-Q gap": targets["clipped_double_q_gap"],
        "audit: clipped double-Q gap, smoothing noise 0": unsmoothed["targets"]["clipped_double_q_gap"],
        "audit: share of targets < 0": targets["share_target_below_zero"],
    }


def interval(diffs):
    n = len(diffs)
    m = statistics.mean(diffs)
    if n < 2:
        return m, float("nan"), float("nan")
    half = student_t.ppf(0.975, n - 1) * statistics.stdev(diffs) / math.sqrt(n)
    return m, m - half, m + half


def main(root: Path):
    seeds = sorted(
        int(p.name.removeprefix("garla-seed"))
        for p in (root / "seed").glob("garla-seed*")
        if (root / "clip" / p.name / "audit.json").exists() and (p / "audit.json").exists()
    )
    rows = {v: [run_measures(root / v / f"garla-seed{s}") for s in seeds] for v in ("seed", "clip")}
    print(f"seeds paired: {seeds}")
    print("| measure | seed's TD3 (per seed) | target_clip [0, 1] (per seed) | clip − seed [95 % CI] |")
    print("|---|---|---|---|")
    for key in rows["seed"][0]:
        a = [r[key] for r in rows["seed"]]
        b = [r[key] for r in rows["clip"]]
        m, lo, hi = interval([y - x for x, y in zip(a, b)])
        fmt = (lambda v: f"{v:,}") if isinstance(a[0], int) else (lambda v: f"{v:.3f}")
        print(f"| {key} | {', '.join(map(fmt, a))} | {', '.join(map(fmt, b))} | {m:+.3f} [{lo:+.3f}, {hi:+.3f}] |")
    print()
    steps_to_end(root, seeds)



def steps_to_end(root: Path, seeds, ks=(1, 2, 5, 10, 15, 20, 30, 40)):
    """Mean over seeds of each variant's min Q of successes k steps from the end."""
    print("| steps to the end k | return γ^(k−1) | " + " | ".join(f"min Q, {v}" for v in ("seed", "clip")) + " |")
    print("|---|---|---|---|")
    table = {}
    for v in ("seed", "clip"):
        for s in seeds:
            for r in csv.DictReader(open(root / v / f"garla-seed{s}" / "steps_to_end.csv")):
                if r["outcome"] == "success":
                    table.setdefault((v, int(r["steps_to_end"])), []).append(
                        (float(r["q_min"]), float(r["observed_return"]))
                    )
    for k in ks:
        cells = [table.get((v, k), []) for v in ("seed", "clip")]
        if any(len(c) < len(seeds) for c in cells):
            continue
        ret = cells[0][0][1]
        means = [f"{statistics.mean(q for q, _ in c):+.3f}" for c in cells]
        print(f"| {k} | {ret:.3f} | {' | '.join(means)} |")


if __name__ == "__main__":
    main(Path(sys.argv[1]))

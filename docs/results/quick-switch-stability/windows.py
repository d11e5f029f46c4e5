#!/usr/bin/env python3
"""Success rate per episode window and agent, paired by seed, from an experiment folder's
episodes.csv: how soon each agent's grasps start to work. Prints a Markdown table of the
mean over seeds ± standard error per window and the paired difference (second agent minus
first) with its 95 % Student-t interval. The two agents: the third and fourth arguments, or
the folder's first two (by name length)."""
import csv, math, pathlib, statistics, sys
from collections import defaultdict

T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
       9: 2.262, 10: 2.228}
WINDOWS = [(0, 100), (100, 250), (250, 500), (500, 1000), (1000, 2000)]

root = pathlib.Path(sys.argv[1])
outcomes = defaultdict(dict)  # (agent, seed) -> {episode: success}
with open(root / "episodes.csv") as f:
    for row in csv.DictReader(f):
        outcomes[(row["agent"], int(row["seed"]))][int(row["episode"])] = row["success"] == "true" or row["success"] == "1"
agents = sorted({a for a, _ in outcomes}, key=lambda a: (len(a), a))
first, second = sys.argv[2:4] if len(sys.argv) >= 4 else agents[:2]
seeds = sorted({s for a, s in outcomes if a == first} & {s for a, s in outcomes if a == second})

def rate(agent, seed, lo, hi):
    eps = outcomes[(agent, seed)]
    window = [eps[e] for e in eps if lo <= e - 1 < hi]
    return sum(window) / len(window)

print(f"| episodes | {first} | {second} | {second} − {first} (95 % t) |")
print("|---|---|---|---|")
for lo, hi in WINDOWS:
    a = [rate(first, s, lo, hi) for s in seeds]
    b = [rate(second, s, lo, hi) for s in seeds]
    d = [y - x for x, y in zip(a, b)]
    se = lambda v: statistics.stdev(v) / math.sqrt(len(v))
    half = T95[len(d) - 1] * se(d)
    mean = statistics.mean
    print(f"| {lo + 1}–{hi} | {100 * mean(a):.1f} ± {100 * se(a):.1f} % | "
          f"{100 * mean(b):.1f} ± {100 * se(b):.1f} % | "
          f"{100 * mean(d):+.1f} [{100 * (mean(d) - half):+.1f}, {100 * (mean(d) + half):+.1f}] |")
print(f"\n{len(seeds)} seeds paired.")

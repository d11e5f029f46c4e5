"""Breakdowns of a clutter report: success by target size, by the detector's probability,
where failed grasps failed, the palm's tracking error, and (in reports that record them)
how high the hand opened over the bin and where the objects that missed it landed.

python3 docs/results/mmgpd/clutter/analyse.py [report.json]
"""
import collections
import json
import statistics
import sys

path = sys.argv[1] if len(sys.argv) > 1 else "docs/results/mmgpd/clutter/report.json"
report = json.load(open(path))
for system in ["5type", "2type", "1type", "geometric"]:
    trials = [t for t in report["trials"] if t["system"] == system]
    by_class = collections.defaultdict(lambda: [0, 0])
    by_probability = collections.defaultdict(lambda: [0, 0])
    stages = collections.Counter()
    causes = collections.Counter()
    tracking = []
    release = []
    strays = []
    unreachable = asked = 0
    for trial in trials:
        unreachable += trial["reach"]["no_pregrasp_solution"]
        asked += sum(trial["reach"].values())
        for attempt, detail in zip(trial["result"]["attempts"], trial["details"]):
            ok = "Success" in attempt["result"]
            by_class[detail["class"]][0] += ok
            by_class[detail["class"]][1] += 1
            tracking.append(detail["tracking_error"])
            if detail["carried"] and "palm_above_rim" in detail:
                release.append(detail["palm_above_rim"])
            for stray in detail.get("strays", []):
                x, y, _ = stray["from_bin_centre"]
                strays.append((x * x + y * y) ** 0.5)
            bin_ = min(int(attempt["probability"] * 5), 4)
            by_probability[bin_][0] += ok
            by_probability[bin_][1] += 1
            if ok:
                continue
            causes[attempt["result"]["Failure"]["cause"]] += 1
            if not detail["touched"]:
                # Before cache format 4 most of these were pushed out by the close, and were
                # counted as `missed` (see the results README).
                stages["not touching the target when the close ended"] += 1
            elif detail["lifted"] == 0:
                stages["touched, nothing came up"] += 1
            elif detail["carried"] == 0:
                stages["came up, fell on the way"] += 1
            else:
                stages["carried over the bin, not in it"] += 1
    tracking.sort()
    print(f"## {system}")
    print("  success by size:", {k: f"{s}/{n} = {s / n:.2f}" for k, (s, n) in sorted(by_class.items())})
    print("  success by probability:", {f"{k / 5:.1f}-{(k + 1) / 5:.1f}": f"{s}/{n} = {s / n:.2f}" for k, (s, n) in sorted(by_probability.items())})
    print("  failures:", dict(stages))
    print("  failure causes:", dict(causes))
    print(f"  palm tracking error: median {statistics.median(tracking) * 1000:.1f} mm, 90th percentile {tracking[int(0.9 * len(tracking))] * 1000:.1f} mm")
    print(f"  pairs asked about with no pre-grasp solution: {unreachable} of {asked}")
    if release:
        release.sort()
        print(f"  palm above the rim when it opened (carried grasps): median {statistics.median(release) * 100:.1f} cm, {release[0] * 100:.1f}-{release[-1] * 100:.1f}")
        strays.sort()
        far = f", {strays[0] * 100:.0f}-{strays[-1] * 100:.0f} cm from the bin's centre" if strays else ""
        print(f"  lifted objects that landed outside the bin: {len(strays)}{far}")

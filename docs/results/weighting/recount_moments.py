"""Recounts the "two moments" tables of docs/results/weighting.md from a study folder.

Run it inside docs/results/weighting/switch (or door). A grasp's stored label at checkpoint E
is its latest outcome in the first E episodes of episodes.csv; "positive now" is a success
rate of at least 1/2 in truth/episode-E.csv, with the policy's training noise (noisy_rate,
the truth the study scores against) and without it (deterministic_rate).
"""

import csv
import sys


def moments(checkpoints):
    episodes = list(csv.DictReader(open("episodes.csv")))
    for e in checkpoints:
        truth = {int(r["grasp_id"]): r for r in csv.DictReader(open(f"truth/episode-{e:07d}.csv"))}
        label, last = {}, {}
        for r in episodes:
            if int(r["episode"]) <= e:
                g = int(r["grasp_id"])
                label[g], last[g] = int(r["success"]), int(r["episode"])
        for column in ("noisy_rate", "deterministic_rate"):
            now = {g: float(truth[g][column]) >= 0.5 for g in truth}
            positives = [g for g in label if label[g] == 1]
            print(
                f"episode {e} ({column}): candidates positive now {sum(now.values())} of {len(truth)}, "
                f"mean success {sum(float(truth[g][column]) for g in truth) / len(truth):.3f}, "
                f"dataset {len(label)}, positive labels {len(positives)}, "
                f"of those positive now {sum(now[g] for g in positives)}, "
                f"dataset grasps positive now {sum(now[g] for g in label)}, "
                f"labels agreeing {sum(label[g] == now[g] for g in label) / len(label):.3f}, "
                f"mean label age {sum(e - last[g] for g in label) / len(label):.1f}"
            )


if __name__ == "__main__":
    moments([int(a) for a in sys.argv[1:]] or [250, 1250])

#!/usr/bin/env python3
"""Read the validation drives of scripts/history_validation.sh and apply its rule.

    scripts/history_validation.py OUT

Only the further tests named V-... (training sections S2 and S3) are read; the S1 tests in the
same results are not looked at. Per method and seed: the late validation completion (the share
of the validation drives completed after each task of the second half of the loaded phase), the
same per car, and the median max|e_y| of the completed ones. Each history choice is compared with
the paper's inputs seed by seed (two-sided exact Wilcoxon signed-rank test, zero differences
dropped). Prints a Markdown table and the choice the rule makes.
"""
import itertools
import json
import pathlib
import statistics
import sys

CHOICES = ["paper", "steer", "measured", "residual", "residual-only"]
METHODS = ["agem", "agem-me"]


def wilcoxon_exact(d):
    """Two-sided exact p of the signed-rank statistic of the non-zero differences `d`."""
    d = [x for x in d if x != 0.0]
    n = len(d)
    if n == 0:
        return 1.0
    order = sorted(range(n), key=lambda i: abs(d[i]))
    ranks = [0.0] * n
    i = 0
    while i < n:
        j = i
        while j + 1 < n and abs(d[order[j + 1]]) == abs(d[order[i]]):
            j += 1
        for k in range(i, j + 1):
            ranks[order[k]] = (i + j) / 2 + 1
        i = j + 1
    w_plus = sum(r for r, x in zip(ranks, d) if x > 0)
    mean = sum(ranks) / 2
    extreme = abs(w_plus - mean)
    count = 0
    for signs in itertools.product([0, 1], repeat=n):
        w = sum(r for r, s in zip(ranks, signs) if s)
        if abs(w - mean) >= extreme - 1e-12:
            count += 1
    return count / 2**n


def seed_scores(results, method):
    phases = results["task_phases"]
    loaded = [i for i, p in enumerate(phases) if p == "loaded"]
    late = set(loaded[len(loaded) // 2 :])
    tests = results["methods"][method]["tests"]
    done, total, ey = {"nominal": 0, "loaded": 0}, {"nominal": 0, "loaded": 0}, []
    for name, rows in tests.items():
        if not name.startswith("V-"):
            continue
        car = name.rsplit("-", 1)[1]
        for row in rows:
            if row["task"] in late:
                total[car] += 1
                if row["completed"]:
                    done[car] += 1
                    ey.append(row["max_abs_ey"])
    share = lambda c: done[c] / total[c] if total[c] else float("nan")
    both = (done["nominal"] + done["loaded"]) / max(1, total["nominal"] + total["loaded"])
    return {"both": both, "nominal": share("nominal"), "loaded": share("loaded"),
            "ey": statistics.median(ey) if ey else float("nan")}


def main(out):
    out = pathlib.Path(out)
    scores = {}
    for choice in CHOICES:
        for seed_dir in sorted((out / choice).glob("seed_*")):
            r = json.loads((seed_dir / "results.json").read_text())
            for m in METHODS:
                scores.setdefault((choice, m), {})[r["seed"]] = seed_scores(r, m)
    print("| inputs | method | late validation completion (both cars) | nominal car | loaded car |"
          " median max abs e_y of completed, m | p vs paper |")
    print("|---|---|---|---|---|---|---|")
    for m in METHODS:
        base = scores.get(("paper", m), {})
        for choice in CHOICES:
            s = scores.get((choice, m), {})
            if not s:
                continue
            seeds = sorted(s)
            col = lambda k: [s[x][k] for x in seeds]
            mean = lambda v: sum(v) / len(v)
            spread = lambda v: f"{min(v):.3f}-{max(v):.3f}"
            paired = [x for x in seeds if x in base]
            p = wilcoxon_exact([s[x]["both"] - base[x]["both"] for x in paired]) if choice != "paper" else None
            print(f"| {choice} | {m} | {mean(col('both')):.3f} ({spread(col('both'))}) | "
                  f"{mean(col('nominal')):.3f} | {mean(col('loaded')):.3f} | "
                  f"{statistics.median(col('ey')):.3f} | {'' if p is None else f'{p:.3f}'} |")
    # The rule (scripts/history_validation.sh).
    me = "agem-me"
    base = scores.get(("paper", me), {})
    mean_of = lambda c: statistics.mean(v["both"] for v in scores[(c, me)].values())
    candidates = []
    for choice in CHOICES[1:]:
        s = scores.get((choice, me))
        if not s:
            continue
        paired = [x for x in s if x in base]
        p = wilcoxon_exact([s[x]["both"] - base[x]["both"] for x in paired])
        if mean_of(choice) > mean_of("paper") and p <= 0.1:
            candidates.append((-mean_of(choice), statistics.median(v["ey"] for v in s.values()), choice))
    chosen = min(candidates)[2] if candidates else "paper"
    print(f"\nchosen by validation: learner.inputs = \"{chosen}\"")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "benches/results/history-validation")

#!/usr/bin/env python3
"""Does one policy drive both cars? Paired over seeds, two `lpt reproduce` folders of a phased
scenario (the same seeds), for example adapt-load with two choices of `learner.inputs`.

    scripts/both_cars.py A B [METHOD...]        (default methods: agem agem-me)

Per method and seed, over the second half of the last phase's tasks: the share of tasks after
which the policy completes the evaluation test (the first car) and the last phase's judging
test (the second car), each alone and both; the median max|e_y| of the completed second-car
drives (its median over seeds). Then B - A per seed, its mean and a two-sided exact Wilcoxon
signed-rank p.
"""
import json
import pathlib
import statistics
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))
from history_validation import wilcoxon_exact  # noqa: E402


def scores(results, method):
    phases = results["task_phases"]
    last = phases[-1]
    tasks = [i for i, p in enumerate(phases) if p == last]
    late = tasks[len(tasks) // 2 :]
    test = results["phase_tests"][last]
    m = results["methods"][method]
    first = {row["task"]: row for row in m["closed_loop"]}
    second = {row["task"]: row for row in m["tests"][test]}
    c1 = [first[k]["completed"] for k in late]
    c2 = [second[k]["completed"] for k in late]
    ey = [second[k]["max_abs_ey"] for k in late if second[k]["completed"]]
    n = len(late)
    return {
        "first car": sum(c1) / n,
        "second car": sum(c2) / n,
        "both": sum(a and b for a, b in zip(c1, c2)) / n,
        "second car median max|e_y|": statistics.median(ey) if ey else float("nan"),
    }


def load(folder):
    out = {}
    for d in sorted(pathlib.Path(folder).glob("seed_*")):
        r = json.loads((d / "results.json").read_text())
        out[r["seed"]] = r
    return out


def main():
    a, b = load(sys.argv[1]), load(sys.argv[2])
    methods = sys.argv[3:] or ["agem", "agem-me"]
    seeds = sorted(set(a) & set(b))
    print(f"A = {sys.argv[1]}, B = {sys.argv[2]}, seeds {seeds}\n")
    print("| method | late share of tasks | A | B | B - A (mean) | p |")
    print("|---|---|---|---|---|---|")
    for m in methods:
        sa = {s: scores(a[s], m) for s in seeds}
        sb = {s: scores(b[s], m) for s in seeds}
        for key in sa[seeds[0]]:
            # Seeds where either run completed no second-car drive have no e_y: left out.
            both = [s for s in seeds if sa[s][key] == sa[s][key] and sb[s][key] == sb[s][key]]
            va = [sa[s][key] for s in both]
            vb = [sb[s][key] for s in both]
            d = [y - x for x, y in zip(va, vb)]
            avg = statistics.median if "e_y" in key else statistics.mean
            print(f"| {m} | {key}{'' if len(both) == len(seeds) else f' ({len(both)} seeds)'} | "
                  f"{avg(va):.3f} | {avg(vb):.3f} | {statistics.mean(d):+.3f} | {wilcoxon_exact(d):.3f} |")


if __name__ == "__main__":
    main()

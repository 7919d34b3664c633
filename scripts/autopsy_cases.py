#!/usr/bin/env python3
"""Tally `lpt autopsy --failed` verdicts over seeds and methods, with the memory's composition
after a task from results.json (docs/results.md, "Why policies fail: three autopsies").

usage: autopsy_cases.py RUN_DIR AUTOPSY_DIR [TASK]
  RUN_DIR      a reproduce folder (seed_N/results.json)
  AUTOPSY_DIR  METHOD/seed_N/autopsy_*.json, as `lpt autopsy --failed --out AUTOPSY_DIR/METHOD/seed_N` writes them
  TASK         1-based task whose memory composition is reported (default 20)
"""
import collections, glob, json, os, sys

run, au = sys.argv[1], sys.argv[2]
task = int(sys.argv[3]) if len(sys.argv) > 3 else 20
methods = sorted(d for d in os.listdir(au) if os.path.isdir(os.path.join(au, d)))
print(f"## verdicts of the tests examined ({au})\n")
print("| method | tests examined (failed) | after task 20 | verdicts (all) | verdicts after task 20 |")
print("|---|---|---|---|---|")
for m in methods:
    allv, late, failed = collections.Counter(), collections.Counter(), 0
    for f in sorted(glob.glob(f"{au}/{m}/seed_*/autopsy_*.json")):
        doc = json.load(open(f))
        a = doc["autopsy"]
        failed += not doc["metrics"]["completed"]
        rule = a["verdict"]["rule"]
        allv[rule] += 1
        if a["task"] > 20:
            late[rule] += 1
    fmt = lambda c: ", ".join(f"{k} {v}" for k, v in c.most_common())
    print(f"| {m} | {sum(allv.values())} ({failed}) | {sum(late.values())} | {fmt(allv)} | {fmt(late)} |")

print(f"\n## the memory after task {task} (median [min, max] over seeds)\n")
def q(v):
    v = sorted(v)
    return f"{v[len(v)//2]:.3g} [{v[0]:.3g}, {v[-1]:.3g}]" if v else "-"
rows = collections.defaultdict(lambda: collections.defaultdict(list))
for f in sorted(glob.glob(f"{run}/seed_*/results.json")):
    r = json.load(open(f))
    for m, rec in r["methods"].items():
        mem = rec.get("memory") or []
        if len(mem) < task:
            continue
        d = mem[task - 1]
        per = dict((t, n) for t, n in d["per_task"])
        first5 = sum(n for t, n in per.items() if t < 5)
        late_fail = sum(1 for c in rec["closed_loop"][20:] if not c["completed"])
        x = rows[m]
        x["size"].append(d["size"])
        x["share of tasks 1-5"].append(first5 / max(d["size"], 1))
        x["lowest |a| bin, memory"].append(d["histogram"][0])
        x["lowest |a| bin, data"].append(d["data_histogram"][0])
        x["KS two-sided"].append(d["action_ks"] or 0)
        x["KS memory<data (the warning's)"].append(d["action_ks_low"] or 0)
        x["vx p50 memory"].append(d["state"][2]["p50"])
        x["vx p50 data"].append(d["data_state"][2]["p50"])
        x["failed evaluation tests after task 20"].append(late_fail)
keys = list(next(iter(rows.values())).keys()) if rows else []
print("| | " + " | ".join(rows) + " |")
print("|---|" + "---|" * len(rows))
for k in keys:
    print(f"| {k} | " + " | ".join(q(rows[m][k]) for m in rows) + " |")

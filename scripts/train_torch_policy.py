#!/usr/bin/env python3
"""A policy trained outside lpt (policies in rather than out): a PyTorch MLP with ReLU fitted to
the samples `lpt collect` writes, exported by torch.onnx.export, then driven by lpt.

    lpt collect --scenario quick --out col
    python3 scripts/train_torch_policy.py col mine.onnx
    lpt experiment --scenario quick --baseline onnx:mine.onnx --out exp

The model takes lpt's input contract ([x_ref, y_ref, vx, vy, r] float32 SI, batch first) and
returns the steering in rad; its scales are inside the graph. Needs torch (pip). Not run by CI.
"""
import csv, glob, sys, time

import numpy as np, torch
torch.manual_seed(0)
rows = []
for f in sorted(glob.glob(sys.argv[1] + "/task_*_train.csv")):
    rows += [[float(v) for v in r] for r in list(csv.reader(open(f)))[1:]]
d = np.array(rows); X, y = torch.tensor(d[:, :5], dtype=torch.float32), torch.tensor(d[:, 5:], dtype=torch.float32)
scale_x = X.abs().max(0).values.clamp(min=1e-3); scale_y = float(y.abs().max())
class Policy(torch.nn.Module):
    def __init__(s):
        super().__init__(); s.net = torch.nn.Sequential(torch.nn.Linear(5, 64), torch.nn.ReLU(), torch.nn.Linear(64, 64), torch.nn.ReLU(), torch.nn.Linear(64, 1))
    def forward(s, state): return s.net(state / scale_x) * scale_y
m = Policy(); opt = torch.optim.Adam(m.parameters(), 1e-3); t0 = time.time()
for epoch in range(300):
    perm = torch.randperm(len(X))
    for i in range(0, len(X), 256):
        b = perm[i:i + 256]; opt.zero_grad(); loss = ((m(X[b]) - y[b]) ** 2).mean(); loss.backward(); opt.step()
print(f"{len(X)} samples, final mse {float(((m(X) - y) ** 2).mean().detach()):.3e} rad^2, {time.time() - t0:.0f} s")
torch.onnx.export(m, (X[:1],), sys.argv[2], input_names=["state"], output_names=["steering"],
                  dynamic_axes={"state": {0: "batch"}, "steering": {0: "batch"}}, dynamo=False)

#!/usr/bin/env python3
"""Hand check of policy export: an exported policy in ONNX Runtime and in PyTorch gives lpt's steering.

    lpt export SAVE --method agem --out agem.onnx
    lpt export SAVE --method agem --out agem.safetensors
    lpt track --section S1 --speed 10 --controller safetensors:agem.safetensors --csv s1.csv
    python3 scripts/check_policy_files.py agem.onnx agem.safetensors s1.csv

Needs numpy, onnx, onnxruntime, torch, safetensors (pip). CI does not run it. The trace's rows
give lpt's commanded steering (delta_cmd) and, from the car's pose and the world-frame preview
point, the policy's input [x_ref, y_ref, vx, vy, r]; both runtimes are fed that input and their
outputs (clamped to the car's limit, lpt.max_steer) compared with delta_cmd. Then 10,000 random
states through both runtimes.
"""
import csv
import json
import sys

import numpy as np
import onnx
import onnxruntime as ort
import safetensors
import torch
from safetensors import safe_open
from safetensors.torch import load_file


def vehicle_frame(r):
    """The policy's input of one trace row: the preview point seen from the CG, heading psi."""
    x, y, psi, px, py = (float(r[k]) for k in ("x", "y", "psi", "preview_x", "preview_y"))
    dx, dy = px - x, py - y
    c, s = np.cos(psi), np.sin(psi)
    return [c * dx + s * dy, -s * dx + c * dy, float(r["vx"]), float(r["vy"]), float(r["r"])]


def torch_policy(path):
    """The README's lines: the safetensors file as an nn.Sequential, scales from its metadata."""
    w = load_file(path)
    meta = safe_open(path, "pt").metadata()
    sizes = [w[f"layers.{2*i}.weight"].shape for i in range(len(w) // 2)]
    layers = sum([[torch.nn.Linear(i, o), torch.nn.Tanh()] for o, i in sizes], [])[:-1]
    net = torch.nn.Sequential(*layers).double()
    net.load_state_dict({k.removeprefix("layers."): v for k, v in w.items()})
    scales = torch.tensor(json.loads(meta["lpt.feature_scales"]), dtype=torch.float64)
    action = float(meta["lpt.action_scale"])
    return lambda state: (net(torch.tensor(state, dtype=torch.float64) / scales) * action).detach().numpy()[:, 0]


def main():
    onnx_path, st_path, trace_path = sys.argv[1:4]
    onnx.checker.check_model(onnx.load(onnx_path), full_check=True)
    rows = list(csv.DictReader(open(trace_path)))
    state = np.array([vehicle_frame(r) for r in rows])
    lpt = np.array([float(r["delta_cmd"]) for r in rows])
    sess = ort.InferenceSession(onnx_path, providers=["CPUExecutionProvider"])
    max_steer = float(sess.get_modelmeta().custom_metadata_map["lpt.max_steer"])
    run_ort = lambda x: sess.run(None, {sess.get_inputs()[0].name: x.astype(np.float32)})[0][:, 0]
    run_torch = torch_policy(st_path)
    ort_cmd = np.clip(run_ort(state), -max_steer, max_steer)
    torch_cmd = np.clip(run_torch(state), -max_steer, max_steer)
    rng = np.random.default_rng(20)
    n = 10_000
    rand = np.column_stack([rng.uniform(0, 6, n), rng.uniform(-2, 2, n), rng.uniform(0, 20, n),
                            rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)]).astype(np.float32)
    r_ort, r_torch = run_ort(rand), run_torch(rand.astype(np.float64))
    print(f"versions: onnxruntime {ort.__version__}, onnx {onnx.__version__}, torch {torch.__version__}, "
          f"safetensors {safetensors.__version__}, numpy {np.__version__}")
    print(f"{trace_path}: {len(rows)} control steps, {int((np.abs(lpt) >= max_steer).sum())} at the steering limit")
    print(f"max |ONNX Runtime - lpt| = {np.abs(ort_cmd - lpt).max():.3e} rad")
    print(f"max |PyTorch f64 - lpt|  = {np.abs(torch_cmd - lpt).max():.3e} rad")
    print(f"{n} random states: max |ONNX Runtime - PyTorch| = {np.abs(r_ort - r_torch).max():.3e} rad "
          f"(|steering| up to {np.abs(r_torch).max():.3f} rad)")


if __name__ == "__main__":
    main()

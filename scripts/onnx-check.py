"""Runs an exported ramm policy (`ramm export onnx`) in ONNX Runtime and compares it with
ramm-core's outputs recorded beside it (`<name>.onnx-check.json`), step after step with the
recurrent state fed back. Prints the worst differences; exits 1 above the tolerance. Optional
--bench N: median seconds of one step (batch 1, one thread) over N runs.

Usage: python onnx-check.py MODEL.onnx CHECK.json [--tol 1e-4] [--bench N]
"""
import argparse
import json
import math
import statistics
import sys
import time

import numpy as np
import onnxruntime as ort


def worse(worst, err):
    """The larger error, NaN once either is NaN (Python's max(0.0, nan) is 0.0)."""
    err = float(err)
    return math.nan if math.isnan(worst) or math.isnan(err) else max(worst, err)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("model")
    ap.add_argument("check")
    ap.add_argument("--tol", type=float, default=1e-4)
    ap.add_argument("--bench", type=int, default=0)
    a = ap.parse_args()
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    s = ort.InferenceSession(a.model, opts, providers=["CPUExecutionProvider"])
    ref = json.load(open(a.check))
    hidden = len(ref["h"][0])
    h = np.zeros((1, 1, hidden), np.float32)
    c = np.zeros((1, 1, hidden), np.float32)
    worst_a = worst_s = 0.0
    for k, obs in enumerate(ref["obs"]):
        x = np.asarray(obs, np.float32)[None, :]
        action, h, c = s.run(None, {"obs": x, "h": h, "c": c})
        worst_a = worse(worst_a, np.abs(action[0] - np.asarray(ref["action"][k])).max())
        worst_s = worse(worst_s, np.abs(h.ravel() - np.asarray(ref["h"][k])).max())
        worst_s = worse(worst_s, np.abs(c.ravel() - np.asarray(ref["c"][k])).max())
    print(f"onnxruntime {ort.__version__} vs ramm-core over {len(ref['obs'])} steps: "
          f"action {worst_a:.2e}, state {worst_s:.2e} (tolerance {a.tol:g})")
    if a.bench:
        x = np.asarray(ref["obs"][0], np.float32)[None, :]
        feeds = {"obs": x, "h": np.zeros((1, 1, hidden), np.float32),
                 "c": np.zeros((1, 1, hidden), np.float32)}
        for _ in range(50):
            s.run(None, feeds)
        times = []
        for _ in range(a.bench):
            t = time.perf_counter()
            s.run(None, feeds)
            times.append(time.perf_counter() - t)
        q = statistics.quantiles(times, n=20)
        print(f"onnxruntime step: median {statistics.median(times) * 1e6:.1f} us, "
              f"p5 {q[0] * 1e6:.1f} us, p95 {q[-1] * 1e6:.1f} us over {a.bench} runs (1 thread)")
    return 0 if worst_a <= a.tol and worst_s <= a.tol else 1


if __name__ == "__main__":
    sys.exit(main())

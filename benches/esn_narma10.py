"""Baseline for docs/PERFORMANCE.md ("ESN baseline"): a 64-node ReservoirPy echo-state
network on the same NARMA10 protocol as `swrc run narma10` (U ~ Uniform(0, 0.5), 1000
burn-in / 5000 train / 5000 test, features [x, x^2] = 128, centred and standardised, SVD
least squares with cut-off 1e-10).

    pip install reservoirpy numpy scipy
    python3 benches/esn_narma10.py [--seeds 5]
    python3 benches/esn_narma10.py --once --seed S --json   # one protocol (swrc bench)

`--once` first runs one untimed protocol (so that first-call costs inside reservoirpy and
numpy are not counted, as in a run of several seeds), then times one with `--seed`; with
`--json` it prints {"wall_s", "nrmse", "seed", "nodes"} on one line. As in the seeds
mode, the wall time is taken inside the script: the imports are not counted.
"""
import argparse
import json
import time

import numpy as np
from reservoirpy.nodes import Reservoir


def narma10(u):
    y = np.zeros(len(u) + 1)
    for n in range(len(u)):
        past = y[max(0, n - 9): n + 1].sum()
        y[n + 1] = 0.3 * y[n] + 0.05 * y[n] * past + 1.5 * u[n] * (u[n - 9] if n >= 9 else 0.0) + 0.1
    return y


def fit_predict(xtr, ytr, xte, rcond=1e-10):
    mu, sd = xtr.mean(0), xtr.std(0)
    sd[sd == 0] = 1.0
    a = (xtr - mu) / sd
    w, *_ = np.linalg.lstsq(a, ytr - ytr.mean(), rcond=rcond)
    return ((xte - mu) / sd) @ w + ytr.mean()


def run(seed, sr, lr, scaling):
    rng = np.random.default_rng(seed)
    while True:
        u = rng.uniform(0, 0.5, 11001)
        y = narma10(u)
        if np.all(np.abs(y) < 10):
            break
    t0 = time.perf_counter()
    res = Reservoir(64, sr=sr, lr=lr, input_scaling=scaling, seed=seed)
    x = res.run(u[:11000, None])
    f = np.hstack([x, x * x])
    pred = fit_predict(f[1000:6000], y[1001:6001], f[6000:11000])
    wall = time.perf_counter() - t0
    t = y[6001:11001]
    return np.sqrt(np.sum((pred - t) ** 2) / np.sum((t - t.mean()) ** 2)), wall


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--sr", type=float, default=0.9)
    ap.add_argument("--lr", type=float, default=1.0)
    ap.add_argument("--input-scaling", type=float, default=1.0)
    ap.add_argument("--once", action="store_true", help="one timed protocol (after an untimed one)")
    ap.add_argument("--seed", type=int, default=1, help="--once: the seed of the timed protocol")
    ap.add_argument("--json", action="store_true", help="--once: print one JSON line")
    args = ap.parse_args()
    if args.once:
        run(args.seed, args.sr, args.lr, args.input_scaling)
        nrmse, wall = run(args.seed, args.sr, args.lr, args.input_scaling)
        if args.json:
            print(json.dumps({"wall_s": wall, "nrmse": float(nrmse), "seed": args.seed, "nodes": 64}))
        else:
            print(f"ESN 64 nodes, seed {args.seed}: NRMSE {nrmse:.3f}, wall {wall:.3f} s")
        return
    out = [run(s, args.sr, args.lr, args.input_scaling) for s in range(1, args.seeds + 1)]
    n = np.array([o[0] for o in out])
    w = np.array([o[1] for o in out])
    print(f"ESN 64 nodes, sr {args.sr}, lr {args.lr}, input scaling {args.input_scaling}: "
          f"NRMSE {n.mean():.3f} +- {n.std(ddof=1):.3f} over {args.seeds} seeds; "
          f"wall per protocol (run + fit) median {np.median(w):.3f} s")


if __name__ == "__main__":
    main()

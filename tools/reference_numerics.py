#!/usr/bin/env python3
"""An independent, deliberately plain implementation of docs/ESTIMATION.md in numpy.

It exists to cross-check `teleop-lab estimate` and `teleop-lab analyze`: it shares no code
with the Rust implementation and follows the document's wording line by line (the a1..a4
form of eq. 6.2, EWRLS exactly as eq. 4.5 prints it, the prediction-error search as a plain
backwards scan). The golden files in lab/tests/data/ were written by it:

    python3 tools/reference_numerics.py estimate IN.csv hc adaptive > OUT.csv
    python3 tools/reference_numerics.py estimate IN.csv kv 0.995 > OUT.csv
    python3 tools/reference_numerics.py analyze SLAVE.csv MASTER.csv [FROM_S] > E.csv

Needs numpy only.
"""
import math
import sys

import numpy as np


def read(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
        assert header[:4] == ["time_s", "x_mm", "xdot_mm_s", "force_n"], header
        rows = [list(map(float, line.split(",")[:4])) for line in f if line.strip()]
    return np.array(rows)


def lam_adaptive(e, lambda_min=0.985, e_max=0.1, sf=10.0):
    a1 = -(1 - lambda_min) / (2 * math.atan(sf))
    a2 = 2 * sf / e_max
    a3 = e_max / 2
    a4 = (1 + lambda_min) / 2
    lam = a1 * math.atan(a2 * (abs(e) - a3)) + a4
    return min(max(lam, lambda_min), 1.0)


def fmt(v):
    if math.isnan(v):
        return "nan"
    return repr(float(v))


def estimate(rec, model, forgetting):
    if model == "kv":
        theta = np.array([0.5, 0.01])
    else:
        theta = np.array([math.log(0.5), 0.01 / 0.5, 2.0])
    P = np.eye(len(theta))
    e_last = 0.0
    out = []
    for t, x, xd, F in rec:
        lam = lam_adaptive(e_last) if forgetting == "adaptive" else float(forgetting)
        gated = x > 0.0 and F > 0.1
        if gated:
            if model == "kv":
                phi, y = np.array([x, xd]), F
            else:
                phi, y = np.array([1.0, xd, math.log(x)]), math.log(F)
            L = P @ phi / (lam + phi @ P @ phi)
            P = (P - np.outer(L, phi @ P)) / lam
            theta = theta + L * (y - phi @ theta)
        if model == "kv":
            k, b, n = theta[0], theta[1], float("nan")
            fm = k * x + b * xd if x >= 0 else 0.0
        else:
            k = math.exp(theta[0])
            b, n = theta[1] * k, theta[2]
            fm = k * x**n + b * x**n * xd if x > 0 else 0.0
        e = F - fm
        if gated:
            e_last = e
        out.append((t, k, b, n, lam, e))
    return out


def sgn(v):
    return int(v > 0) - int(v < 0)


def analyze(slave, master, from_s=-math.inf, window=2.0):
    out = []
    for ts, xs, xds, fs in slave:
        if ts < from_s:
            continue
        cand = {j for j in range(len(master)) if master[j, 0] < ts and master[j, 0] >= ts - window}
        km = -1
        for j in sorted(cand, reverse=True):
            if j - 1 not in cand:
                continue
            da, db = master[j - 1, 1] - xs, master[j, 1] - xs
            if da * db <= 0:
                pick = j - 1 if abs(da) < abs(db) else j
                if sgn(master[pick, 2]) == sgn(xds):
                    km = pick
                    break
        out.append((ts, km, master[km, 3] - fs if km >= 0 else float("nan")))
    return out


def main():
    cmd = sys.argv[1]
    if cmd == "estimate":
        rec = read(sys.argv[2])
        print("time_s,k,b,n,lambda,e_est_n")
        for row in estimate(rec, sys.argv[3], sys.argv[4]):
            print(",".join(fmt(v) for v in row))
    elif cmd == "analyze":
        slave, master = read(sys.argv[2]), read(sys.argv[3])
        from_s = float(sys.argv[4]) if len(sys.argv) > 4 else -math.inf
        print("time_s,k_m,e_pred_n")
        for t, km, e in analyze(slave, master, from_s):
            print(f"{fmt(t)},{km},{fmt(e)}")
    else:
        sys.exit(f"unknown command {cmd}")


if __name__ == "__main__":
    main()

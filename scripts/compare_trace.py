#!/usr/bin/env python3
"""Compare a servoflow signals.csv with a reference trace (traces_r1/case_*.csv).
Usage: compare_trace.py SIGNALS.csv TRACE.csv DEPTH_COL VPHAT_PREFIX
Tolerance (equations.md §11): |a − b| ≤ 1e-6 · max(|b|, RMS of that column)."""
import csv, sys, math
sig, ref = sys.argv[1], sys.argv[2]
depth_col = sys.argv[3] if len(sys.argv) > 3 else "depth.depth"
vphat = sys.argv[4] if len(sys.argv) > 4 else "fusion.velocity"
S = list(csv.DictReader(open(sig)))
R = list(csv.DictReader(open(ref)))
m = {"f_u": "camera.feature[0]", "f_v": "camera.feature[1]", "Z_true": "plant.depth", "Z_hat": depth_col,
     "vP_x": "plant.target_velocity[0]", "vP_y": "plant.target_velocity[1]", "vP_z": "plant.target_velocity[2]",
     "vPhat_x": vphat + "[0]", "vPhat_y": vphat + "[1]", "vPhat_z": vphat + "[2]",
     "v_cx": "law.twist[0]", "v_cy": "law.twist[1]", "v_cz": "law.twist[2]", "w_cx": "law.twist[3]", "w_cy": "law.twist[4]", "w_cz": "law.twist[5]"}
worst = 0.0
for rc, sc in m.items():
    if sc not in S[0]:
        print(f"{rc}: column {sc} not recorded"); continue
    b = [float(r[rc]) for r in R]; a = [float(s[sc]) for s in S]
    rms = math.sqrt(sum(x * x for x in b) / len(b))
    ratio = max(abs(x - y) / max(abs(y), rms, 1e-300) for x, y in zip(a, b))
    worst = max(worst, ratio)
    print(f"{rc:8s} max |a-b|/max(|b|,rms) = {ratio:.2e}")
print("worst", f"{worst:.2e}", "PASS" if worst <= 1e-6 else "FAIL")

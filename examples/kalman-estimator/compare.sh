#!/usr/bin/env bash
# Tracking error against estimate noise, DOB vs Kalman filter, at equal pixel noise, on R1.
# Usage (from the repository root): examples/kalman-estimator/compare.sh [SIGMA_PX] [OUT_DIR]
# Prints a Markdown table; every run's folder stays under OUT_DIR.
set -euo pipefail
sigma="${1:-0.5}"
out="${2:-runs/kalman-compare}"
file=examples/kalman-estimator/pipeline.toml
bin="${SERVOFLOW_KALMAN:-target/release/servoflow-kalman}"
[ -x "$bin" ] || cargo build --release -p servoflow-example-kalman
r=$(python3 -c "print(max($sigma**2, 1e-4))")   # KF r = σ² px² (floor for σ = 0)
run() { # name variant est_block sets...
  local name=$1 variant=$2; shift 2
  "$bin" run "$file" --variant "$variant" --set pixel_noise="$sigma" "$@" --out "$out/$name" --quiet >/dev/null
}
for h in 1 2 5 10; do
  run "no_foe-h$h" no_foe --set dob_bandwidth=$h
  run "proposed-h$h" proposed --set dob_bandwidth=$h
done
for q in 10 100 1000 10000 100000; do
  run "kalman-q$q" kalman --set kf_q=$q --set kf_r="$r"
done
run classical classical
python3 - "$out" "$sigma" <<'PY'
import csv, json, math, os, sys
out, sigma = sys.argv[1], sys.argv[2]
def stats(name, est):
    d = os.path.join(out, name)
    s = json.load(open(os.path.join(d, "summary.json")))
    e = s["error_norm_px"]["mean"]
    tv = s.get("target_velocity_error_mps", {}).get("rms")
    perp = math.hypot(tv[0], tv[1]) * 1e3 if tv else float("nan")
    hf = float("nan")
    if est:
        rows = list(csv.DictReader(open(os.path.join(d, "signals.csv"))))
        cols = [f"{est}[{i}]" for i in range(3)]
        v = [[float(r[c]) for c in cols] for r in rows]
        t = [float(r["t"]) for r in rows]
        # after the start-up transient (t ≥ 2 s), where the first estimate jumps from 0
        dif = [sum((a - b) ** 2 for a, b in zip(v[k], v[k - 1])) for k in range(1, len(v)) if t[k] >= 2.0]
        hf = math.sqrt(sum(dif) / len(dif)) * 1e3
    return e, perp, hf
print(f"R1, pixel noise σ = {sigma} px (seed 0)\n")
print("| estimator | gain | mean ‖e‖ px | RMS (v̂_P − v_P)_xy mm/s | RMS Δv̂ per tick (t ≥ 2 s) mm/s |")
print("|---|---|---:|---:|---:|")
rows = [("classical (none)", "–", "classical", None)]
rows += [("DOB alone (no_foe)", f"h = {h} rad/s", f"no_foe-h{h}", "dob.velocity") for h in (1, 2, 5, 10)]
rows += [("DOB + FOE (proposed)", f"h = {h} rad/s", f"proposed-h{h}", "dob.velocity") for h in (1, 2, 5, 10)]
rows += [("Kalman (kalman)", f"q = {q} px²/s³", f"kalman-q{q}", "kf.velocity") for q in (10, 100, 1000, 10000, 100000)]
for label, gain, name, est in rows:
    e, perp, hf = stats(name, est)
    f = lambda x: "–" if math.isnan(x) else f"{x:.2f}"
    print(f"| {label} | {gain} | {e:.2f} | {f(perp)} | {f(hf)} |")
PY

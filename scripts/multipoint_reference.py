#!/usr/bin/env python3
"""Independent numpy reference of the N-point moving-target scheme (multipoint.md §4–§5).

Written from the spec (multipoint.md §1–§5, equations.md §1–§4, §9, §11, interface.md's
four_points.toml params), not from servoflow's Rust code. It writes the stored traces of
tests/data/multipoint/, which tests/integration/four_points_moving.rs compares with
pipelines/four_points.toml sample by sample. Needs numpy only; the Rust tests never run it.

    python3 scripts/multipoint_reference.py            # (re)writes tests/data/multipoint/*.csv

What it implements, per tick k (t_k = k·dt, rows 0 … N−1; row k is the state before ν_k):
  * Plant (multipoint.md §3): world = the initial camera frame, wMc(0) = I, wMo(0) = cMo(0)
    (translation + theta-u). Camera wMc ← wMc·exp(dt[ν]^), the exact SE(3) exponential of the
    applied body twist (series below ‖ω‖dt = 1e-3, where the closed form loses digits).
    Target: orientation fixed, position wMo(0).t + v·t + a⊙(sin(ωt+φ) − sin φ)
    (interface.md); its world velocity v + a⊙ω⊙cos(ωt+φ), expressed in the camera frame, is v_P.
  * Projection (§1): cP_i = cMw·wMo·oP_i, f_i = λ(X_i/Z_i, Y_i/Z_i), Z_i = true depth; every point
    is used (no image bounds). Desired f_d, Z_d from cdMo the same way. e = f_d − f (2N).
  * Law (§2): ν = Ĵ⁺ k e + [v̂_P; 0], Ĵ = J(f, Ẑ) (current), J(f_d, Z_d) (desired) or their mean;
    pseudo-inverse by SVD, singular values < 1e-6·σ_max dropped.
  * Twist saturation (§3, vpSimulatorCamera): if some |v_i| > 1 m/s or |ω_i| > 90°/s, ν ← s ν
    with s = min_i(limit_i/|ν_i|). The compensation is added before it (§4).
  * Per-point depth observers (equations.md §3, forward Euler, 1/Ẑ clipped to [1/z_max, 1/z_min]):
    x̂_i = (f̂_i, 1/Ẑ_i), x̂_i(0) = (f_i(0), 1/Z̄), input u = (v_applied − v̂_P, ω_applied).
  * Stacked DOB (§4): w_i(0) = f_i(0); r = f − w; v̂_P = −J_v(f, Ẑ)⁺ h r (SVD, 1e-6);
    w ← w + dt[J(f, Ẑ) ν_applied + h r].
  * Variants (§5): classical_true (true Z, no v̂), classical (Z̄, no v̂), ideal (true Z, true v_P),
    proposed (observers + DOB + compensation), constant_depth (Z̄ in law and DOB + compensation),
    no_compensation (observers + DOB running, no compensation).

Scenarios (their params are the `--set` values the Rust test uses; every other param is
four_points.toml's default: λ = 800 px, dt = 0.04 s, k = 0.5, cdMo = (0, 0, 0.75) no rotation,
Z̄ = Ẑ₀ = 0.75 m, k1 = k2 = 10, k3 = 2e-4, h = 5, z ∈ [0.05, 20] m, saturation on, interaction current):
  sin4   4-point square, ViSP's tutorial cMo(0) (0.15, −0.1, 1.0) m, θu (10°, −10°, 50°);
         sinusoid a = (0.10, 0.05, 0.05) m, ω = (1.0, 1.5, 0.7) rad/s, φ = (0, π/2, 0.3); 15 s.
  five   5-point non-coplanar target (the square + (0.03, 0.02, −0.12) m), cMo(0) (−0.1, 0.05, 1.2) m,
         θu (−15°, 20°, −30°); constant velocity (0.02, −0.01, 0.01) m/s plus a sinusoid
         a = (0.05, 0.08, 0.06) m, ω = (0.8, 1.2, 0.5) rad/s, φ = (0.2, 0, 1.0); 15 s.
  sat4   (ideal, proposed, no_compensation only) the sin4 sinusoid from a far pose (0.5, −0.4, 2.0) m, θu (20°, −25°, 70°) with k = 1.5:
         the twist saturates in the first seconds (tests that the observers take the applied twist); 10 s.
  sin4_mean  (classical, proposed only) sin4 with interaction = "mean": ViSP's mean law with
         estimated depths; 15 s.

Columns of each trace (full float precision, Python repr): t; e{i}u, e{i}v (px,
f_d − f); err_norm_px; Z{i} (true depth, m); zhat{i} (the depth the law uses, m); vhat_x, _y, _z (v̂_P
the law adds or would add, m/s; 0 for classical*, the true v_P for ideal); vP_x, _y, _z (true v_P in
the camera frame, m/s); nu0 … nu5 (applied twist); sat_scale; cam_tx, _ty, _tz (m) and cam_tux,
_tuy, _tuz (theta-u, rad) of wMc.
"""

import math
import os
import sys

import numpy as np

LAM = 800.0
DT = 0.04
GAIN = 0.5
ZBAR = 0.75
K1, K2, K3 = 10.0, 10.0, 2e-4
H = 5.0
Z_MIN, Z_MAX = 0.05, 20.0
V_MAX, W_MAX = 1.0, math.pi / 2.0
RCOND = 1e-6
D = math.pi / 180.0

SQUARE = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
FIVE = SQUARE + [[0.03, 0.02, -0.12]]
VARIANTS = ["classical_true", "classical", "ideal", "proposed", "constant_depth", "no_compensation"]


def skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rot_theta_u(tu):
    """Rotation matrix of a theta-u vector (Rodrigues)."""
    tu = np.asarray(tu, dtype=float)
    th = math.sqrt(tu @ tu)
    if th == 0.0:
        return np.eye(3)
    k = skew(tu / th)
    return np.eye(3) + math.sin(th) * k + (1.0 - math.cos(th)) * (k @ k)


def theta_u(r):
    """Theta-u vector of a rotation matrix (angle by atan2, away from π)."""
    v = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    s = math.sqrt(v @ v)
    c = 0.5 * (np.trace(r) - 1.0)
    th = math.atan2(s, c)
    if s < 1e-300:
        return np.zeros(3)
    return v / s * th


def pose(t, tu_deg):
    """4×4 homogeneous matrix from a translation (m) and theta-u (degrees)."""
    m = np.eye(4)
    m[:3, :3] = rot_theta_u(np.array(tu_deg, dtype=float) * D)
    m[:3, 3] = t
    return m


def exp_twist(nu, dt):
    """exp(dt [ν]^) for a body twist ν = (v, ω): exact SE(3) exponential."""
    v = np.asarray(nu[:3], dtype=float) * dt
    w = np.asarray(nu[3:], dtype=float) * dt
    th = math.sqrt(w @ w)
    k = skew(w)
    t2 = th * th
    if th < 1e-3:
        # Series: the closed forms lose digits to cancellation for small θ (θ⁶ ≲ 1e-18 dropped).
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
        c = 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0
    else:
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / t2
        c = (th - math.sin(th)) / (t2 * th)
    r = np.eye(3) + a * k + b * (k @ k)
    vm = np.eye(3) + b * k + c * (k @ k)
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = vm @ v
    return m


def project(c_m_o, pts):
    """Features f (2N, px) and depths Z (N, m) of the target points seen from pose cMo."""
    p = (c_m_o[:3, :3] @ np.asarray(pts, dtype=float).T).T + c_m_o[:3, 3]
    f = np.empty(2 * len(p))
    f[0::2] = LAM * p[:, 0] / p[:, 2]
    f[1::2] = LAM * p[:, 1] / p[:, 2]
    return f, p[:, 2].copy()


def interaction(f, z):
    """Stacked interaction matrix J(f, Z), 2N × 6 (equations.md §1 per point)."""
    n = len(z)
    j = np.zeros((2 * n, 6))
    for i in range(n):
        u, v, zi = f[2 * i], f[2 * i + 1], z[i]
        j[2 * i] = [-LAM / zi, 0.0, u / zi, u * v / LAM, -(LAM + u * u / LAM), v]
        j[2 * i + 1] = [0.0, -LAM / zi, v / zi, LAM + v * v / LAM, -u * v / LAM, -u]
    return j


def saturate(nu):
    """vpSimulatorCamera's whole-twist scaling; returns (scaled twist, scale)."""
    lim = np.array([V_MAX] * 3 + [W_MAX] * 3)
    s = 1.0
    for i in range(6):
        if abs(nu[i]) > lim[i]:
            s = min(s, lim[i] / abs(nu[i]))
    return nu * s, s


def observer_step(x, y, u):
    """One forward-Euler step of one point's depth observer (equations.md §3)."""
    x1, x2, x3 = x
    y1, y2 = y
    alpha = np.array(
        [
            [-LAM * x3, 0.0, y1 * x3, y1 * y2 / LAM, -(LAM + y1 * y1 / LAM), y2],
            [0.0, -LAM * x3, y2 * x3, LAM + y2 * y2 / LAM, -y1 * y2 / LAM, -y1],
            [0.0, 0.0, x3 * x3, y2 * x3 / LAM, -y1 * x3 / LAM, 0.0],
        ]
    )
    e1, e2 = y1 - x1, y2 - x2
    c1 = -LAM * u[0] + y1 * u[2]
    c2 = -LAM * u[1] + y2 * u[2]
    beta = np.array([K1 * e1, K2 * e2, K3 * (c1 * e1 + c2 * e2)])
    xn = x + DT * (alpha @ u + beta)
    xn[2] = min(max(xn[2], 1.0 / Z_MAX), 1.0 / Z_MIN)
    return xn


def simulate(sc, variant):
    pts = sc["points"]
    n = len(pts)
    gain = sc.get("gain", GAIN)
    inter = sc.get("interaction", "current")
    steps = int(round(sc["duration"] / DT))
    w_m_o0 = pose(*sc["initial_pose"])
    f_d, z_d = project(pose([0.0, 0.0, 0.75], [0.0, 0.0, 0.0]), pts)
    j_d = interaction(f_d, z_d)
    a = np.array(sc.get("amplitude", [0.0] * 3))
    om = np.array(sc.get("omega", [0.0] * 3))
    ph = np.array(sc.get("phase", [0.0] * 3))
    vel = np.array(sc.get("velocity", [0.0] * 3))
    w_m_c = np.eye(4)
    observers = variant in ("proposed", "no_compensation")
    dob = variant in ("proposed", "constant_depth", "no_compensation")
    rows = []
    xh = None
    w = None
    for k in range(steps):
        t = k * DT
        w_m_o = w_m_o0.copy()
        w_m_o[:3, 3] += vel * t + a * (np.sin(om * t + ph) - np.sin(ph))
        v_world = vel + a * om * np.cos(om * t + ph)
        c_m_w = np.linalg.inv(w_m_c)
        f, z = project(c_m_w @ w_m_o, pts)
        v_p = w_m_c[:3, :3].T @ v_world
        if k == 0:
            xh = [np.array([f[2 * i], f[2 * i + 1], 1.0 / ZBAR]) for i in range(n)]
            w = f.copy()
        if variant in ("classical_true", "ideal"):
            zh = z.copy()
        elif observers:
            zh = np.array([1.0 / x[2] for x in xh])
        else:
            zh = np.full(n, ZBAR)
        vhat = np.zeros(3)
        if dob:
            r = f - w
            vhat = -np.linalg.pinv(interaction(f, zh)[:, :3], rcond=RCOND) @ (H * r)
        elif variant == "ideal":
            vhat = v_p.copy()
        e = f_d - f
        if inter == "current":
            j = interaction(f, zh)
        elif inter == "desired":
            j = j_d
        else:
            j = 0.5 * (interaction(f, zh) + j_d)
        nu = np.linalg.pinv(j, rcond=RCOND) @ (gain * e)
        if variant in ("ideal", "proposed", "constant_depth"):
            nu[:3] += vhat
        nu_a, s = saturate(nu)
        rows.append(
            [t, *e, math.sqrt(e @ e), *z, *zh, *vhat, *v_p, *nu_a, s,
             *w_m_c[:3, 3], *theta_u(w_m_c[:3, :3])]
        )
        # Updates with the applied twist (multipoint.md §4), then the plant (§3).
        if observers:
            u = np.concatenate([nu_a[:3] - vhat, nu_a[3:]])
            xh = [observer_step(xh[i], f[2 * i:2 * i + 2], u) for i in range(n)]
        if dob:
            w = w + DT * (interaction(f, zh) @ nu_a + H * (f - w))
        w_m_c = w_m_c @ exp_twist(nu_a, DT)
    return rows


def header(n):
    h = ["t"]
    h += [f"e{i}{c}" for i in range(n) for c in "uv"]
    h += ["err_norm_px"]
    h += [f"Z{i}" for i in range(n)] + [f"zhat{i}" for i in range(n)]
    h += ["vhat_x", "vhat_y", "vhat_z", "vP_x", "vP_y", "vP_z"]
    h += [f"nu{i}" for i in range(6)] + ["sat_scale"]
    h += ["cam_tx", "cam_ty", "cam_tz", "cam_tux", "cam_tuy", "cam_tuz"]
    return h


SIN = dict(amplitude=[0.10, 0.05, 0.05], omega=[1.0, 1.5, 0.7], phase=[0.0, math.pi / 2, 0.3])
SCENARIOS = {
    "sin4": dict(points=SQUARE, initial_pose=([0.15, -0.1, 1.0], [10.0, -10.0, 50.0]),
                 duration=15.0, **SIN),
    "five": dict(points=FIVE, initial_pose=([-0.1, 0.05, 1.2], [-15.0, 20.0, -30.0]),
                 duration=15.0, velocity=[0.02, -0.01, 0.01], amplitude=[0.05, 0.08, 0.06],
                 omega=[0.8, 1.2, 0.5], phase=[0.2, 0.0, 1.0]),
    "sat4": dict(points=SQUARE, initial_pose=([0.5, -0.4, 2.0], [20.0, -25.0, 70.0]),
                 gain=1.5, duration=10.0, variants=["ideal", "proposed", "no_compensation"], **SIN),
    "sin4_mean": dict(points=SQUARE, initial_pose=([0.15, -0.1, 1.0], [10.0, -10.0, 50.0]),
                      duration=15.0, interaction="mean", variants=["classical", "proposed"], **SIN),
}


def main():
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "data", "multipoint")
    os.makedirs(out, exist_ok=True)
    for name, sc in SCENARIOS.items():
        for variant in sc.get("variants", VARIANTS):
            rows = simulate(sc, variant)
            path = os.path.join(out, f"{name}_{variant}.csv")
            with open(path + ".tmp", "w") as fh:
                fh.write(",".join(header(len(sc["points"]))) + "\n")
                for r in rows:
                    fh.write(",".join(repr(float(x)) for x in r) + "\n")
            os.replace(path + ".tmp", path)
            last = rows[-1]
            print(f"{name:10s} {variant:16s} rows {len(rows)}  final ‖e‖ {last[1 + 2 * len(sc['points'])]:.4f} px",
                  file=sys.stderr)


if __name__ == "__main__":
    main()

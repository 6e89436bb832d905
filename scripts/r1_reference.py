#!/usr/bin/env python3
"""Independent reference of the single-point R1 loop, written from the spec only.

Sources: /work/shared/spec/equations.md §0–§11 (per-sample ordering §9, reference configuration §11)
and scenarios.md (scenario R1, its variants and what each one wires). Nothing here is translated
from the Rust code: it is one plain numpy loop, so a sign or a term wrong in a servoflow block is
not reproduced here.

Usage:
  scripts/r1_reference.py check [TRACE_DIR]   # reproduce tests/data/traces_r1/case_*.csv, print the
                                              # largest deviation per column (§11 metric)
  scripts/r1_reference.py generate [OUT_DIR]  # write tests/data/r1_scenarios/<scenario>_<variant>.csv
                                              # and scenarios.csv (the parameters of each scenario)

Variants (scenarios.md): classical, proposed, no_foe, constant_depth, no_compensation, ideal.
Columns written: the traces_r1 columns (t, f_u, f_v, Z_true, Z_hat, vP, vPhat, v_c, w_c), then
e_norm (‖f_d − f‖, px) and mu (the along-ray relative velocity of the FOE fusion, m/s; 0 where
the variant has no fusion).
"""

import math
import os
import sys

import numpy as np

# Gains and guards: equations.md §11 (block defaults = R1 values; K, k1..k3, h are per scenario).
K_GAIN = 1.0
K1, K2, K3 = 10.0, 10.0, 2e-4
H_BW = 5.0
Z_MIN, Z_MAX = 0.05, 20.0
VZ_MAX = 0.5
MAX_SINGULAR_RATIO = 0.3
MIN_RAY_SIN = math.sin(math.radians(2.0))
MIN_FLOW_PX = 1e-6
MIN_TRACKS = 6
BORDER_MARGIN_PX = 30.0
WIDTH, HEIGHT = 640.0, 480.0

R1 = dict(
    focal=800.0,
    dt=0.01,
    duration=30.0,
    depth_guess=1.226,
    offset=(0.0, 0.0, 1.476),
    amplitude=(0.30, 0.20, -0.25),
    omega=(0.4, 0.6, 0.3),
    phase=(0.0, 0.0, math.pi / 2),
    h=H_BW,
    gain=K_GAIN,
    k1=K1,
    k2=K2,
    k3=K3,
    patch_size=0.05,
    patch_points=5,
)

VARIANTS = ["classical", "proposed", "no_foe", "constant_depth", "no_compensation", "ideal"]
# `proposed` with the z-estimators (c) line LS and (d) divergence of §6 (pipeline: foe_method).
EXTRA_VARIANTS = ["proposed_line_ls", "proposed_divergence"]

# What each variant wires (scenarios.md table): depth source, velocity estimate, compensation.
WIRING = {
    "classical": ("guess", None, False),
    "proposed": ("observer", "fusion", True),
    "no_foe": ("observer", "dob", True),
    "constant_depth": ("guess", "fusion", True),
    "no_compensation": ("observer", "fusion", False),
    "ideal": ("true", "true", True),
}

COLUMNS = [
    "t", "f_u", "f_v", "Z_true", "Z_hat", "vP_x", "vP_y", "vP_z",
    "vPhat_x", "vPhat_y", "vPhat_z", "v_cx", "v_cy", "v_cz", "w_cx", "w_cy", "w_cz",
    "e_norm", "mu",
]


def skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def se3_exp(v, w, dt):
    """exp(dt [ν]^) of a body twist (§1): rotation by Rodrigues, translation V(φ)·v·dt."""
    phi = np.asarray(w) * dt
    rho = np.asarray(v) * dt
    th = math.sqrt(float(phi @ phi))
    S = skew(phi)
    S2 = S @ S
    if th < 1e-5:
        a = 1.0 - th * th / 6.0  # sin θ/θ
        b = 0.5 - th * th / 24.0  # (1 − cos θ)/θ²
        c = 1.0 / 6.0 - th * th / 120.0  # (θ − sin θ)/θ³
    else:
        a = math.sin(th) / th
        b = 2.0 * math.sin(th / 2.0) ** 2 / (th * th)
        c = (th - math.sin(th)) / th**3
    R = np.eye(3) + a * S + b * S2
    V = np.eye(3) + b * S + c * S2
    return R, V @ rho


def interaction(f, Z, lam):
    """J_f(f, Z) of §1, 2 × 6."""
    u, v = f
    return np.array([
        [-lam / Z, 0.0, u / Z, u * v / lam, -(lam + u * u / lam), v],
        [0.0, -lam / Z, v / Z, lam + v * v / lam, -u * v / lam, -u],
    ])


def right_pinv(J):
    """J† = Jᵀ (J Jᵀ)⁻¹ for a full-row-rank 2-row J (§1, closed-form 2 × 2 inverse)."""
    G = J @ J.T
    det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    Ginv = np.array([[G[1, 1], -G[0, 1]], [-G[1, 0], G[0, 0]]]) / det
    return J.T @ Ginv


def ray(f, lam):
    """n(f): unit vector along the projection ray of f (§0)."""
    n = np.array([f[0], f[1], lam])
    return n / math.sqrt(float(n @ n))


def project(Pc, lam):
    """Ideal pinhole, centred px (§0); Pc is (..., 3)."""
    return lam * Pc[..., :2] / Pc[..., 2:3]


def foe_mu(pbar, dbar, f, vperp, vcbar, lam, mu_prev, method="homogeneous_ls", zh=None, dt=None):
    """§6 FOE estimator + §7 lag-consistent μ with the §10 guards; returns (μ, held).

    method: "homogeneous_ls" (§6b, the reference), "line_ls" (§6c: μ in closed form on the line
    through f along its flow), "divergence" (§6d: affine fit d_i = a + b (p_i − f_P), v̂_Rz = −Ẑ b/dt).
    """
    if len(dbar) < MIN_TRACKS:
        return mu_prev, True
    norms = np.sqrt((dbar**2).sum(axis=1))
    if np.median(norms) < MIN_FLOW_PX:
        return mu_prev, True
    if abs(f[0]) > WIDTH / 2 - BORDER_MARGIN_PX or abs(f[1]) > HEIGHT / 2 - BORDER_MARGIN_PX:
        return mu_prev, True
    du, dv = dbar[:, 0], dbar[:, 1]
    pu, pv = pbar[:, 0], pbar[:, 1]
    M = np.stack([-dv, du, (dv * pu - du * pv) / lam], axis=1)
    n = ray(f, lam)
    a = vperp - vcbar  # v̂_R = a + μ n (§7)
    if method == "line_ls":
        mn = M @ n
        mu = -float(mn @ (M @ a)) / float(mn @ mn)
        return max(-VZ_MAX, min(VZ_MAX, mu)), False
    if method == "divergence":
        dp = pbar - pbar.mean(axis=0)
        dd = dbar - dbar.mean(axis=0)
        b = float((dp * dd).sum()) / float((dp * dp).sum())
        vrz = -zh * b / dt
        mu = (vrz - a[2]) / n[2]
        return max(-VZ_MAX, min(VZ_MAX, mu)), False
    _, s, vt = np.linalg.svd(M)
    if s[1] <= 0.0 or s[2] / s[1] > MAX_SINGULAR_RATIO:
        return mu_prev, True
    q = vt[2] / np.linalg.norm(vt[2])
    nq = np.cross(n, q)
    nq2 = float(nq @ nq)
    if math.sqrt(nq2) < MIN_RAY_SIN:
        return mu_prev, True
    mu = -float(np.cross(vperp - vcbar, q) @ nq) / nq2
    return max(-VZ_MAX, min(VZ_MAX, mu)), False


def simulate(sc, variant):
    """Runs one scenario × variant; returns an (N, len(COLUMNS)) array.

    `variant` is a scenarios.md variant, or `proposed_line_ls` / `proposed_divergence`: `proposed`
    with the other z-estimators of §6 (c), (d)."""
    method = "homogeneous_ls"
    if variant.startswith("proposed_"):
        method = variant[len("proposed_"):]
        variant = "proposed"
    depth_src, vel_src, comp = WIRING[variant]
    lam, dt, h, z0 = sc["focal"], sc["dt"], sc["h"], sc["depth_guess"]
    kg, k1, k2, k3 = sc["gain"], sc["k1"], sc["k2"], sc["k3"]
    ticks = int(round(sc["duration"] / dt))
    off, amp = np.array(sc["offset"], float), np.array(sc["amplitude"], float)
    om, ph = np.array(sc["omega"], float), np.array(sc["phase"], float)
    g = np.linspace(-sc["patch_size"] / 2, sc["patch_size"] / 2, sc["patch_points"])
    patch_rel = np.array([[x, y, 0.0] for y in g for x in g])
    Rc, pc = np.eye(3), np.zeros(3)  # camera pose in the world (world = initial camera frame)
    fd = np.zeros(2)
    xhat = w = dbar = prev_patch = None
    vcbar = np.zeros(3)
    prev_omega = np.zeros(3)
    mu = 0.0
    out = np.zeros((ticks, len(COLUMNS)))
    for k in range(ticks):
        t = k * dt
        # 1 measure (plant state at t_k)
        Pw = off + amp * np.sin(om * t + ph)
        Vw = amp * om * np.cos(om * t + ph)
        Pcam = Rc.T @ (Pw - pc)
        Z = Pcam[2]
        f = project(Pcam, lam)
        if Z <= 0 or abs(f[0]) >= WIDTH / 2 or abs(f[1]) >= HEIGHT / 2:
            raise RuntimeError(f"{variant}: the feature leaves the image at tick {k}")
        vP = Rc.T @ Vw
        patch = project((Pw + patch_rel - pc) @ Rc, lam)
        if k == 0:
            xhat = np.array([f[0], f[1], 1.0 / z0])
            w = f.copy()
        # 2 depth used by the law and the DOB
        zh = {"observer": 1.0 / xhat[2], "guess": z0, "true": Z}[depth_src]
        e = fd - f
        # 3 disturbance observer output
        r = f - w
        Jh = interaction(f, zh, lam)
        A = np.array([[-lam, 0.0, f[0]], [0.0, -lam, f[1]]])
        vperp = -right_pinv(A / zh) @ (h * r)
        # 4 FOE fusion (flows over [k−1, k], de-rotated with ω_{k−1}, low-passed with the DOB pole)
        held = True
        if k >= 1:
            pbar = 0.5 * (patch + prev_patch)
            d = np.empty_like(patch)
            for i, pb in enumerate(pbar):
                Jw = interaction(pb, 1.0, lam)[:, 3:]
                d[i] = (patch[i] - prev_patch[i]) - dt * Jw @ prev_omega
            dbar = d if dbar is None else dbar + h * dt * (d - dbar)
            if vel_src == "fusion":
                mu, held = foe_mu(pbar, dbar, f, vperp, vcbar, lam, mu, method, zh, dt)
        if vel_src == "fusion":
            vhat = vperp + mu * ray(f, lam)
        elif vel_src == "dob":
            vhat = vperp
        elif vel_src == "true":
            vhat = vP
        else:
            vhat = np.zeros(3)
        # 5 IBVS law (eq. 5; classical without the compensation)
        nu = right_pinv(Jh) @ (kg * e)
        if comp:
            nu[:3] += vhat
        out[k] = [t, f[0], f[1], Z, zh, *vP, *vhat, *nu, math.hypot(e[0], e[1]),
                  mu if vel_src == "fusion" else 0.0]
        # 6 depth observer (§3, forward Euler, input u = (v_c − v̂_P, ω_c))
        u = np.concatenate([nu[:3] - vhat, nu[3:]])
        y1, y2 = f
        x3 = xhat[2]
        alpha = np.array([
            [-lam * x3, 0.0, y1 * x3, y1 * y2 / lam, -(lam + y1 * y1 / lam), y2],
            [0.0, -lam * x3, y2 * x3, lam + y2 * y2 / lam, -y1 * y2 / lam, -y1],
            [0.0, 0.0, x3 * x3, y2 * x3 / lam, -y1 * x3 / lam, 0.0],
        ])
        e1, e2 = y1 - xhat[0], y2 - xhat[1]
        c1 = -lam * u[0] + y1 * u[2]
        c2 = -lam * u[1] + y2 * u[2]
        beta = np.array([k1 * e1, k2 * e2, k3 * (c1 * e1 + c2 * e2)])
        xhat = xhat + dt * (alpha @ u + beta)
        xhat[2] = min(max(xhat[2], 1.0 / Z_MAX), 1.0 / Z_MIN)
        # 7 DOB state and the camera-velocity filter
        w = w + dt * (Jh @ nu + h * r)
        vcbar = vcbar + h * dt * (nu[:3] - vcbar)
        prev_omega = nu[3:].copy()
        prev_patch = patch
        # 8 plant: T_{k+1} = T_k · exp(dt [ν_k]^)
        dR, dp = se3_exp(nu[:3], nu[3:], dt)
        pc = pc + Rc @ dp
        Rc = Rc @ dR
    return out


R1O_TABLE = {
    "classical": (88.6494, 56.9155, 59.3928),
    "proposed": (38.0486, 7.6506, 8.9765),
    "no_foe": (38.0486, 7.6494, 8.9759),
    "constant_depth": (38.0486, 7.7493, 9.0596),
    "no_compensation": (84.8519, 54.5823, 57.1299),
    "ideal": (38.0486, 1.4009, 4.9281),
}

TRACE_CASES = {
    "case_a": "classical",
    "case_b": "proposed",
    "case_c": "no_foe",
    "case_d": "constant_depth",
    "case_e2": "no_compensation",
    "case_f": "ideal",
}


def read_csv(path):
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def check(trace_dir):
    """Compares with traces_r1 by the §11 metric |a − b| / max(|b|, RMS of the column)."""
    worst = 0.0
    for case, variant in TRACE_CASES.items():
        header, ref = read_csv(os.path.join(trace_dir, case + ".csv"))
        got = simulate(R1, variant)
        if got.shape[0] != ref.shape[0]:
            raise SystemExit(f"{case}: {got.shape[0]} samples vs {ref.shape[0]}")
        line = []
        for j, name in enumerate(header):
            a, b = got[:, COLUMNS.index(name)], ref[:, j]
            rms = math.sqrt(float((b**2).mean()))
            if rms < 1e-12:  # analytically zero column (w_cz): round-off only
                dev = float(np.abs(a - b).max())
                line.append(f"{name} {dev:.1e}abs")
                continue
            dev = float((np.abs(a - b) / np.maximum(np.abs(b), rms)).max())
            worst = max(worst, dev)
            line.append(f"{name} {dev:.1e}")
        e = got[:, COLUMNS.index("e_norm")]
        print(f"{case} ({variant}): max {e.max():.4f} mean {e.mean():.4f} "
              f"rms {math.sqrt((e**2).mean()):.4f}")
        print("   " + ", ".join(line))
    print(f"largest relative deviation over all cases and columns: {worst:.2e}")
    # R1o (scenarios.md): the reference table of the off-centre start, printed to 4 decimals.
    r1o = dict(R1, offset=(0.05, -0.03, 1.476))
    for variant, want in R1O_TABLE.items():
        e = simulate(r1o, variant)[:, COLUMNS.index("e_norm")]
        got = (e.max(), e.mean(), math.sqrt((e**2).mean()))
        ok = all(abs(g - w) <= 0.5e-4 + 1e-12 for g, w in zip(got, want))
        print(f"R1o {variant}: {got[0]:.4f} {got[1]:.4f} {got[2]:.4f} "
              f"(scenarios.md {want[0]} {want[1]} {want[2]}) {'ok' if ok else 'DIFFERS'}")
    return worst


# "Not tuned to R1" scenarios (scenarios.md, Beyond R1): every named parameter changed.
SCENARIOS = {
    # Off-centre start, shorter focal length, faster sampling, a low depth guess.
    "s1": dict(R1, focal=600.0, dt=0.005, duration=8.0, depth_guess=1.0,
               offset=(0.04, 0.02, 1.3), amplitude=(0.2, 0.25, 0.15),
               omega=(0.7, 0.5, 0.4), phase=(0.3, 1.0, 0.0)),
    # Longer focal length, slower sampling, a high depth guess, another DOB bandwidth.
    "s2": dict(R1, focal=1000.0, dt=0.02, duration=20.0, depth_guess=1.6,
               offset=(-0.05, 0.03, 2.0), amplitude=(0.1, 0.3, -0.2),
               omega=(0.9, 0.3, 0.5), phase=(0.0, 0.0, 1.2), h=2.0, k1=8.0, k2=12.0),
    # Centred start, a target approaching the camera, a depth guess 4 % long, another IBVS gain
    # and a faster depth adaptation k3.
    "s3": dict(R1, focal=700.0, dt=0.01, duration=15.0, depth_guess=1.3,
               offset=(0.0, 0.0, 1.25), amplitude=(0.25, -0.15, 0.3),
               omega=(0.5, 0.8, 0.2), phase=(0.0, 0.0, 0.0), gain=1.5, k3=1e-3),
}

# The pipeline parameter (pipelines/r1.toml [params]) of each scenario key.
PARAM_NAMES = dict(focal="focal_px", dt="dt", duration="duration", depth_guess="depth_guess",
                   offset="target_offset", amplitude="target_amplitude",
                   omega="target_omega", phase="target_phase", h="dob_bandwidth",
                   gain="ibvs_gain", k1="k1", k2="k2", k3="k3")


def fmt(x):
    return repr(float(x))


def generate(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, "scenarios.csv"), "w") as fh:
        fh.write("scenario,param,value\n")
        for name, sc in SCENARIOS.items():
            for key, param in PARAM_NAMES.items():
                v = sc[key]
                val = "[" + ", ".join(fmt(x) for x in v) + "]" if isinstance(v, tuple) else fmt(v)
                fh.write(f'{name},{param},"{val}"\n')
    for name, sc in SCENARIOS.items():
        for variant in VARIANTS + (EXTRA_VARIANTS if name == "s1" else []):
            got = simulate(sc, variant)
            path = os.path.join(out_dir, f"{name}_{variant}.csv")
            with open(path, "w") as fh:
                fh.write(",".join(COLUMNS) + "\n")
                for row in got:
                    fh.write(",".join("%.17g" % x for x in row) + "\n")
            e = got[:, COLUMNS.index("e_norm")]
            print(f"{name} {variant}: {got.shape[0]} samples, ‖e‖ max {e.max():.4f} "
                  f"mean {e.mean():.4f}, Z_true {got[:, 3].min():.3f}–{got[:, 3].max():.3f}")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    cmd = sys.argv[1] if len(sys.argv) > 1 else "check"
    if cmd == "check":
        d = sys.argv[2] if len(sys.argv) > 2 else os.path.join(root, "tests/data/traces_r1")
        check(d)
    elif cmd == "generate":
        d = sys.argv[2] if len(sys.argv) > 2 else os.path.join(root, "tests/data/r1_scenarios")
        generate(d)
    else:
        raise SystemExit(__doc__)


if __name__ == "__main__":
    main()

"""The Kalman target-velocity estimator of examples/kalman-estimator (Rust block
`kalman_velocity_estimator`) rewritten in NumPy as a servoflow Python block, `kalman_py`.

Importing this module registers the block type. Model (see the Rust crate's doc for the
derivation): per image axis the state is (p, d), p the predicted feature (px) and d the
target-induced feature velocity (px/s), with a constant-velocity model

    p_{k+1} = p_k + dt (J_f(f_k, Ẑ_k) ν_k + d_k),   d_{k+1} = d_k + w_k
    F = [[1, dt], [0, 1]],  Q = q [[dt³/3, dt²/2], [dt²/2, dt]],  f_k = p_k + n_k,  n_k ~ N(0, r)

and the output v̂_P = −J_v†(f, Ẑ) d̂ (minimum norm, ⊥ the projection ray; `equations.md` §1, §4).
Both axes share one 2×2 covariance and gain. A drop-in for `disturbance_observer`.
"""

import numpy as np

import servoflow


def interaction_matrix(f, z, lam):
    """J_f(f, Z) of one point feature (2×6), px per (m/s, rad/s) (`equations.md` §1)."""
    u, v = f
    return np.array(
        [
            [-lam / z, 0.0, u / z, u * v / lam, -(lam + u * u / lam), v],
            [0.0, -lam / z, v / z, lam + v * v / lam, -u * v / lam, -u],
        ]
    )


def translational_pinv(f, z, lam):
    """J_v†(f, Z) = Z·Aᵀ(AAᵀ)⁻¹ with A = [[−λ, 0, f_u], [0, −λ, f_v]]; None when AAᵀ is singular."""
    a = np.array([[-lam, 0.0, f[0]], [0.0, -lam, f[1]]])
    m = a @ a.T
    det = m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]
    if det == 0.0 or not np.isfinite(det):
        return None
    inv = np.array([[m[1, 1], -m[0, 1]], [-m[1, 0], m[0, 0]]]) / det
    return (a.T @ inv) * z


@servoflow.block("kalman_py")
class KalmanVelocityEstimator:
    """Kalman target-velocity estimator in NumPy (drop-in for disturbance_observer)."""

    inputs = {"feature": 2, "depth": 1, "twist": 6, "visible": 1}
    outputs = {"velocity": 3, "image_velocity": 2}
    P = servoflow.param
    params = {
        "focal_px": P(800.0, unit="px", doc="focal length λ", gt=0),
        "q": P(1000.0, unit="px²/s³", doc="process noise: PSD of the image-plane acceleration", min=0),
        "r": P(0.25, unit="px²", doc="measurement noise: variance of the measured feature", gt=0),
        "initial_velocity_std": P(100.0, unit="px/s", doc="initial velocity std", min=0),
        "z_min": P(0.05, unit="m", doc="depth floor if the depth input is not positive", gt=0),
        "lost_time_constant": P(1.0, unit="s", doc="decay of the held estimate when lost", gt=0),
    }
    # The innovation uses this tick's feature and visibility; J_v† this tick's depth; the twist
    # enters only the prediction (update).
    feedthrough = {
        "velocity": ["feature", "visible", "depth"],
        "image_velocity": ["feature", "visible"],
    }

    def __init__(self):
        # The params' bounds were checked with the pipeline (a bad value is a PipelineError at its
        # position in the file); the attributes are set before __init__ runs.
        self.reset()

    def reset(self):
        self.initialised = False
        self.lost = False
        self.pos = np.zeros(2)
        self.vel = np.zeros(2)
        self.cov = np.zeros((2, 2))
        self.gain = np.zeros(2)
        self.v_hold = np.zeros(3)
        self.d_hold = np.zeros(2)

    def depth(self, inputs):
        z = inputs["depth"][0]
        return z if (z > 0.0 and np.isfinite(z)) else self.z_min

    def to_velocity(self, f, z, d):
        pinv = translational_pinv(f, z, self.focal_px)
        return np.zeros(3) if pinv is None else -(pinv @ d)

    def predict_cov(self, dt):
        F = np.array([[1.0, dt], [0.0, 1.0]])
        Q = self.q * np.array([[dt * dt * dt / 3.0, dt * dt / 2.0], [dt * dt / 2.0, dt]])
        self.cov = F @ self.cov @ F.T + Q

    def output(self, t, inputs):
        f = inputs["feature"]
        lost_now = inputs["visible"][0] < 0.5
        if not self.initialised or lost_now or self.lost or not np.all(np.isfinite(f)):
            return {"velocity": self.v_hold, "image_velocity": self.d_hold}
        d = self.vel + self.gain[1] * (f - self.pos)
        return {"velocity": self.to_velocity(f, self.depth(inputs), d), "image_velocity": d}

    def update(self, t, inputs):
        dt = self.dt
        if inputs["visible"][0] < 0.5:
            self.lost = True
            decay = np.exp(-dt / self.lost_time_constant)
            self.v_hold = self.v_hold * decay
            self.d_hold = self.d_hold * decay
            self.vel = self.vel * decay
            self.predict_cov(dt)
            return
        f, nu = inputs["feature"], inputs["twist"]
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(nu))):
            return
        z = self.depth(inputs)
        if not self.initialised:
            self.pos = f.copy()
            self.vel = np.zeros(2)
            self.cov = np.array([[self.r, 0.0], [0.0, self.initial_velocity_std**2]])
            self.initialised = True
        elif self.lost:
            self.pos = f.copy()
            self.cov[0, 0] = self.r
            self.cov[0, 1] = 0.0
            self.cov[1, 0] = 0.0
            self.lost = False
        else:
            k = self.gain
            eps = f - self.pos
            self.pos = self.pos + k[0] * eps
            self.vel = self.vel + k[1] * eps
            s = self.cov[0, 0] + self.r
            self.cov = self.cov - np.outer(k, k) * s
            self.cov = 0.5 * (self.cov + self.cov.T)
        self.d_hold = self.vel.copy()
        self.v_hold = self.to_velocity(f, z, self.vel)
        j = interaction_matrix(f, z, self.focal_px)
        self.pos = self.pos + dt * (j @ nu + self.vel)
        self.predict_cov(dt)
        s = self.cov[0, 0] + self.r
        self.gain = np.array([self.cov[0, 0] / s, self.cov[1, 0] / s])
        state = np.concatenate([self.pos, self.vel, self.cov.ravel(), self.v_hold])
        if not np.all(np.isfinite(state)):
            self.reset()


#: The variant that puts `kalman_py` into pipelines/r1.toml in place of the DOB (and of the FOE
#: fusion, whose job the filter's ⊥-ray estimate takes, as the Rust example's `kalman` variant).
#: Append it to r1.toml's text (see `r1_with_kalman`); TYPE is `kalman_py` or, for the Rust
#: reference, `kalman_velocity_estimator`.
VARIANT = """
[variants.{name}]
description = "depth observer + Kalman target-velocity estimator ({type}) in place of the DOB + compensation"
remove_blocks = ["dob", "fusion"]
[variants.{name}.blocks.kf]
type = "{type}"
focal_px = "$focal_px"
q = {q!r}
r = {r!r}
[[variants.{name}.wire]]
from = "camera.feature"
to = "kf.feature"
[[variants.{name}.wire]]
from = "depth.depth"
to = "kf.depth"
[[variants.{name}.wire]]
from = "law.twist"
to = "kf.twist"
[[variants.{name}.wire]]
from = "camera.visible"
to = "kf.visible"
[[variants.{name}.wire]]
from = "kf.velocity"
to = "law.compensation"
[[variants.{name}.wire]]
from = "kf.velocity"
to = "depth.target_velocity"
[variants.{name}.metrics]
target_velocity_estimate = "kf.velocity"
"""


def r1_with_kalman(r1_text, name="kalman_py", type="kalman_py", q=1000.0, r=0.25):
    """r1.toml's text with the variant `name` that runs the Kalman block `type` instead of the DOB."""
    return r1_text + VARIANT.format(name=name, type=type, q=float(q), r=float(r))

"""The paper's figures from `servoflow.run` results, with matplotlib: scenario R1 with classical
IBVS, the proposed scheme (depth observer + DOB + FOE + compensation) and the NumPy Kalman block
of kalman_block.py in place of the DOB.

    python examples/python/figures.py [--out DIR] [--duration S]

Writes DIR/error_norm.png (visual error norm ‖e‖, px), DIR/depth.png (true vs estimated depth,
m), DIR/target_velocity.png (true vs estimated target velocity, m/s) and DIR/paths.png (camera and
target paths, m), and prints the mean ‖e‖ of each run. Needs matplotlib (pip install matplotlib).
"""

import argparse
import pathlib
import sys
import tempfile

import numpy as np

import servoflow

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from kalman_block import r1_with_kalman  # noqa: E402  (registers the `kalman_py` block)

ROOT = HERE.parents[1]


def vec(r, name, n):
    """The n components of a vector signal `name` as an (N, n) array (views of r.data)."""
    return np.stack([r.signals[f"{name}[{i}]"] for i in range(n)], axis=1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/python-figures", help="output folder")
    ap.add_argument("--duration", type=float, default=None, help="simulated time, s")
    args = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sets = {} if args.duration is None else {"duration": args.duration}
    with tempfile.TemporaryDirectory() as tmp:
        pipeline = pathlib.Path(tmp) / "r1_kalman.toml"
        pipeline.write_text(r1_with_kalman((ROOT / "pipelines" / "r1.toml").read_text()))
        runs = {
            "classical": servoflow.run(pipeline, variant="classical", set=sets),
            "proposed": servoflow.run(pipeline, variant="proposed", set=sets),
            "Kalman (NumPy block)": servoflow.run(pipeline, variant="kalman_py", set=sets),
        }
    estimators = {"proposed": ("depth.depth", "fusion.velocity"),
                  "Kalman (NumPy block)": ("depth.depth", "kf.velocity")}

    fig, ax = plt.subplots(figsize=(7, 4))
    for label, r in runs.items():
        e = np.hypot(r.signals["true_error.out[0]"], r.signals["true_error.out[1]"])
        ax.plot(r.signals["t"], e, label=label)
        print(f"{label}: mean ‖e‖ = {r.summary['error_norm_px']['mean']:.4f} px")
    ax.set(xlabel="t [s]", ylabel="‖e‖ [px]", title="Visual error norm (R1)")
    ax.legend()
    fig.savefig(out / "error_norm.png", dpi=120, bbox_inches="tight")

    fig, ax = plt.subplots(figsize=(7, 4))
    r = runs["proposed"]
    ax.plot(r.signals["t"], r.signals["plant.depth"], "k", label="true Z")
    for label, (depth, _) in estimators.items():
        ax.plot(runs[label].signals["t"], runs[label].signals[depth], "--", label=f"Ẑ, {label}")
    ax.set(xlabel="t [s]", ylabel="depth [m]", title="Depth: true vs estimated")
    ax.legend()
    fig.savefig(out / "depth.png", dpi=120, bbox_inches="tight")

    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    true_v = vec(r, "plant.target_velocity", 3)
    for i, a in enumerate(axes):
        a.plot(r.signals["t"], true_v[:, i], "k", label="true")
        for label, (_, vel) in estimators.items():
            a.plot(runs[label].signals["t"], vec(runs[label], vel, 3)[:, i], "--", label=label)
        a.set_ylabel(f"v_P,{'xyz'[i]} [m/s]")
    axes[0].set_title("Target velocity: true vs estimated")
    axes[0].legend()
    axes[-1].set_xlabel("t [s]")
    fig.savefig(out / "target_velocity.png", dpi=120, bbox_inches="tight")

    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    for label, rr in runs.items():
        c = vec(rr, "plant.camera_pose", 3)
        ax.plot(c[:, 0], c[:, 1], c[:, 2], label=f"camera, {label}")
    tp = vec(r, "plant.target_pose", 3)
    ax.plot(tp[:, 0], tp[:, 1], tp[:, 2], "k", label="target")
    ax.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="Camera and target paths")
    ax.legend(fontsize=7)
    fig.savefig(out / "paths.png", dpi=120, bbox_inches="tight")
    print(f"figures: {out}")


if __name__ == "__main__":
    main()

"""The NumPy Kalman block of examples/python equals the Rust one of examples/kalman-estimator."""

import re

import numpy as np
import pytest

import servoflow
from conftest import read_signals_csv
from kalman_block import r1_with_kalman


def test_numpy_kalman_equals_rust_kalman_on_r1(root, kalman_cli, tmp_path):
    p = tmp_path / "r1_kalman.toml"
    text = r1_with_kalman((root / "pipelines/r1.toml").read_text())
    p.write_text(r1_with_kalman(text, name="kalman_rs", type="kalman_velocity_estimator"))
    kalman_cli("run", p, "--variant", "kalman_rs", "--out", tmp_path / "rs", "--quiet")
    columns, rs = read_signals_csv(tmp_path / "rs" / "signals.csv")
    r = servoflow.run(p, variant="kalman_py")
    assert r.columns == columns
    kf = [j for j, c in enumerate(columns) if c.startswith("kf.")]
    assert len(kf) == 5 and np.abs(rs[:, kf]).max() > 1e-3
    np.testing.assert_allclose(r.data, rs, rtol=0, atol=1e-9)
    err = r.summary["error_norm_px"]["mean"]
    print(f"\nR1 with the NumPy Kalman: mean ‖e‖ {err:.4f} px, {r.summary['wall_time_s']:.3f} s")


def test_cost_of_r1_with_one_python_block(root, tmp_path, record_property):
    p = tmp_path / "r1_kalman.toml"
    text = r1_with_kalman((root / "pipelines/r1.toml").read_text())
    p.write_text(text)
    py = min(servoflow.run(p, variant="kalman_py").summary["wall_time_s"] for _ in range(3))
    rust = min(servoflow.run(p, variant="proposed").summary["wall_time_s"] for _ in range(3))
    record_property("r1_python_kalman_s", py)
    record_property("r1_all_rust_s", rust)
    print(f"\nR1 (3000 ticks): all-Rust proposed {rust * 1e3:.1f} ms, with the NumPy Kalman {py * 1e3:.1f} ms")
    assert py > 0 and rust > 0


def test_kalman_param_bounds_are_reported_at_their_toml_position(root, tmp_path):
    p = tmp_path / "r1_kalman.toml"
    text = r1_with_kalman((root / "pipelines/r1.toml").read_text(), r=0.0)
    p.write_text(text)
    line = text.splitlines().index("r = 0.0") + 1
    with pytest.raises(servoflow.PipelineError) as e:
        servoflow.validate(p)
    assert re.search(rf"r1_kalman\.toml:{line}:5: .*`r`.*must be > 0", str(e.value)), str(e.value)
    kf = {b["type"]: b for b in servoflow.blocks()}["kalman_py"]
    r = next(x for x in kf["params"] if x["name"] == "r")
    assert r["unit"] == "px²" and r["default"] == 0.25

"""servoflow.run, validate and blocks against the command line."""

import json
import re

import numpy as np
import pytest

import servoflow
from conftest import read_signals_csv


def test_classical_mean_error_is_the_clis(root):
    r = servoflow.run(root / "pipelines/r1.toml", variant="classical")
    assert round(r.summary["error_norm_px"]["mean"], 4) == 56.1738
    assert r.summary["completed"] is True


def test_signals_and_summary_equal_the_cli_bit_for_bit(root, cli, tmp_path, monkeypatch):
    cli("run", "pipelines/r1.toml", "--variant", "classical", "--out", tmp_path / "cli", "--quiet")
    monkeypatch.chdir(root)  # the same relative path as the CLI's (pipeline.toml names it)
    r = servoflow.run("pipelines/r1.toml", variant="classical", out=tmp_path / "py")
    columns, data = read_signals_csv(tmp_path / "cli" / "signals.csv")
    assert list(r.signals) == columns == r.columns
    for j, c in enumerate(columns):
        a = r.signals[c]
        assert a.dtype == np.float64 and a.shape == (data.shape[0],)
        assert np.array_equal(a.view(np.uint64), data[:, j].view(np.uint64)), c
    # The folder written by run(out=...) is the CLI's, byte for byte (but the wall time).
    for name in ("signals.csv", "pipeline.toml"):
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()
    cli_summary = json.loads((tmp_path / "cli" / "summary.json").read_text())
    for s in (cli_summary, r.summary):
        s.pop("wall_time_s")
    assert r.summary == cli_summary


def test_signals_are_views_of_one_array(root):
    r = servoflow.run(root / "pipelines/r1.toml", variant="classical", set={"duration": 2.0})
    assert r.data.shape == (200, len(r.columns))
    for a in r.signals.values():
        assert np.shares_memory(a, r.data)
    assert r.signals["t"][1] == 0.01


def test_to_pandas(root):
    pd = pytest.importorskip("pandas")
    r = servoflow.run(root / "pipelines/r1.toml", variant="classical", set={"duration": 1.0})
    df = r.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == r.columns and len(df) == 100
    assert np.array_equal(df["true_error.out[0]"].to_numpy(), r.signals["true_error.out[0]"])


def test_set_and_seed_are_the_clis(root, cli, tmp_path):
    args = {"duration": 3.0, "ibvs_gain": 2, "pixel_noise": 0.5}
    cli("run", "pipelines/r1.toml", "--set", "duration=3.0", "--set", "ibvs_gain=2",
        "--set", "pixel_noise=0.5", "--seed", "7", "--out", tmp_path, "--quiet")
    r = servoflow.run(root / "pipelines/r1.toml", set=args, seed=7)
    _, data = read_signals_csv(tmp_path / "signals.csv")
    assert np.array_equal(r.data, data)
    other = servoflow.run(root / "pipelines/r1.toml", set=args, seed=8)
    assert not np.array_equal(r.data, other.data)


def test_pipeline_errors_carry_file_line_col(root, tmp_path):
    with pytest.raises(servoflow.PipelineError, match=r"r1\.toml:\d+:\d+: unknown variant `nope`"):
        servoflow.run(root / "pipelines/r1.toml", variant="nope")
    bad = tmp_path / "bad.toml"
    bad.write_text('[run]\ndt = 0.01\nduration = 1.0\n\n[blocks.g]\ntype = "gian"\n')
    with pytest.raises(servoflow.PipelineError) as e:
        servoflow.validate(bad)
    assert re.search(r"bad\.toml:6:8: .*gian", str(e.value)), str(e.value)
    with pytest.raises(servoflow.PipelineError, match="duration"):
        servoflow.run(root / "pipelines/r1.toml", set={"duration": "long"})
    with pytest.raises(ValueError):
        servoflow.run(root / "pipelines/r1.toml", seed=-1)


def test_validate_and_blocks(root):
    assert servoflow.validate(root / "pipelines/r1.toml") == 6
    names = {b["type"] for b in servoflow.blocks()}
    assert {"gain", "disturbance_observer", "kinematic_plant"} <= names


def test_a_failed_run_raises_run_error_and_writes_nothing(tmp_path):
    # A fixed-point loop with gain 2 diverges: the engine stops the run.
    p = tmp_path / "loop.toml"
    p.write_text(
        '[run]\ndt = 0.1\nduration = 1.0\n[blocks.c]\ntype = "constant"\nvalue = 1.0\n'
        '[blocks.s]\ntype = "sum"\n[blocks.g]\ntype = "gain"\nk = 2.0\n'
        '[[wire]]\nfrom = "c.out"\nto = "s.a"\n[[wire]]\nfrom = "s.out"\nto = "g.in"\n'
        '[[wire]]\nfrom = "g.out"\nto = "s.b"\n'
        '[[loop]]\nblocks = ["s", "g"]\npolicy = "fixed_point"\n'
    )
    with pytest.raises(servoflow.RunError, match="did not converge"):
        servoflow.run(p, out=tmp_path / "out")
    assert not (tmp_path / "out").exists()

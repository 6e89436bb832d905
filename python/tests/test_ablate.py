"""servoflow.ablate against `servoflow ablate`."""

import csv

import pytest

import servoflow
from test_blocks import GAIN_PIPELINE


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _as_text(v):
    return "" if v is None else (repr(v) if isinstance(v, float) else str(v))


def test_rows_equal_the_clis_ablation_csv(root, cli, tmp_path):
    cli("ablate", "pipelines/r1.toml", "--variants", "classical,proposed", "--seeds", "2",
        "--out", tmp_path / "cli")
    rows = servoflow.ablate(root / "pipelines/r1.toml", variants=["classical", "proposed"], seeds=2,
                            out=tmp_path / "py")
    expected = _rows(tmp_path / "cli" / "ablation.csv")
    assert len(rows) == len(expected) == 2
    assert [r["variant"] for r in rows] == ["classical", "proposed"]
    # Classical IBVS is noise-free: both seeds give the single run's mean error.
    assert round(rows[0]["error_mean_px"], 4) == 56.1738 and rows[0]["failed_runs"] == 0
    assert rows[1]["error_mean_px"] < rows[0]["error_mean_px"]
    for got, want in zip(rows, expected):
        assert list(got) == list(want)
        for k in want:
            # Each cell is the CSV's text read as int/float (None when empty); the text is the same.
            assert got[k] == servoflow._cell(want[k]), k
            if isinstance(got[k], float):
                assert float(want[k]) == got[k]
    assert (tmp_path / "py" / "ablation.csv").read_bytes() == (tmp_path / "cli" / "ablation.csv").read_bytes()


def test_every_variant_without_out_leaves_no_folder(root, tmp_path, monkeypatch):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)
    rows = servoflow.ablate(root / "pipelines/r1.toml", set={"duration": 2.0}, jobs=2)
    assert [r["variant"] for r in rows] == ["proposed", "classical", "no_foe", "constant_depth",
                                           "no_compensation", "ideal"]
    assert list(tmp_path.iterdir()) == []


def test_ablate_argument_errors(root):
    with pytest.raises(servoflow.PipelineError, match="unknown variant `nope`"):
        servoflow.ablate(root / "pipelines/r1.toml", variants=["nope"])
    with pytest.raises(ValueError):
        servoflow.ablate(root / "pipelines/r1.toml", seeds=0)


def test_python_blocks_run_inside_parallel_ablate(tmp_path):
    import test_blocks  # noqa: F401  (registers py_gain)

    p = tmp_path / "g.toml"
    p.write_text(GAIN_PIPELINE.format(type="py_gain", duration=2.0) +
                 '[variants.a]\nparams = { k = 1.5 }\n[variants.b]\nparams = { k = -3.0 }\n')
    rows = servoflow.ablate(p, seeds=3, jobs=2)
    assert [r["variant"] for r in rows] == ["a", "b"]
    assert all(r["failed_runs"] == 0 and r["samples"] == 200 for r in rows)
    # ‖g.out‖ scales with |k|: 3.0 / 1.5 = 2 (same sine source), to the CSV's 6 decimals.
    assert abs(rows[1]["error_mean_px"] - 2.0 * rows[0]["error_mean_px"]) <= 2e-6
    # The same grid on one thread gives the same table: the runs share no state.
    assert servoflow.ablate(p, seeds=3, jobs=1) == rows

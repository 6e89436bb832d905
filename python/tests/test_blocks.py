"""Blocks written in Python: equal to the Rust ones, errors, params, cost."""

import re
import time

import numpy as np
import pytest

import servoflow

GAIN_PIPELINE = """
[params]
k = 2.5

[run]
dt = 0.01
duration = {duration}
seed = 0

[blocks.src]
type = "sine"
amplitude = [1.0, 2.0]
omega = 4.4

[blocks.g]
type = "{type}"
k = "$k"

[blocks.rust]
type = "gain"
k = "$k"

[[wire]]
from = "src.out"
to = "g.in"

[[wire]]
from = "src.out"
to = "rust.in"

[metrics]
error = "g.out"
"""


@servoflow.block("py_gain")
class PyGain:
    """out = k·in (a Python copy of the Rust `gain`, for two-element signals)."""

    inputs = {"in": 2}
    outputs = {"out": 2}
    params = {"k": 1.0}

    def output(self, t, inputs):
        return {"out": self.k * inputs["in"]}


def _pipeline(tmp_path, type="py_gain", duration=5.0, name="p.toml"):
    p = tmp_path / name
    p.write_text(GAIN_PIPELINE.format(type=type, duration=duration))
    return p


def test_python_gain_equals_rust_gain(tmp_path):
    r = servoflow.run(_pipeline(tmp_path), set={"k": -1.75})
    for i in range(2):
        py, rs = r.signals[f"g.out[{i}]"], r.signals[f"rust.out[{i}]"]
        assert np.array_equal(py, rs)
        assert np.abs(rs).max() > 1.0  # a real signal, not zeros


def test_python_block_is_listed(tmp_path):
    b = {x["type"]: x for x in servoflow.blocks()}["py_gain"]
    assert b["params"][0]["name"] == "k"


@servoflow.block("py_raises")
class Raises:
    inputs = {"in": 2}
    outputs = {"out": 2}
    params = {"k": 1.0, "at": 0.5}

    def output(self, t, inputs):
        if t >= self.at:
            helper_that_fails(t)
        return {"out": inputs["in"]}


def helper_that_fails(t):
    raise ZeroDivisionError(f"boom at {t}")


def test_exception_raises_run_error_with_name_and_traceback(tmp_path):
    out = tmp_path / "out"
    with pytest.raises(servoflow.RunError) as e:
        servoflow.run(_pipeline(tmp_path, "py_raises"), out=out)
    msg = str(e.value)
    assert "Python block `g` (type `py_raises`) raised in output()" in msg
    assert "Traceback (most recent call last)" in msg
    assert "helper_that_fails" in msg and "ZeroDivisionError: boom at 0.5" in msg
    assert isinstance(e.value.__cause__, ZeroDivisionError)
    assert not out.exists()  # nothing written, not even a partial folder


def test_exception_inside_ablate_is_a_run_error(tmp_path):
    with pytest.raises(servoflow.RunError, match=r"(?s)py_raises.*ZeroDivisionError"):
        servoflow.ablate(_pipeline(tmp_path, "py_raises"), seeds=2, jobs=2)


def test_bad_params_are_reported_at_their_toml_position(tmp_path):
    p = _pipeline(tmp_path)
    text = p.read_text().replace('k = "$k"\n\n[blocks.rust]', 'k = "fast"\nkk = 1.0\n\n[blocks.rust]')
    p.write_text(text)
    lines = text.splitlines()
    k_line = next(i for i, l in enumerate(lines, 1) if l == 'k = "fast"')
    with pytest.raises(servoflow.PipelineError) as e:
        servoflow.validate(p)
    msg = str(e.value)
    assert re.search(rf"p\.toml:{k_line}:5: .*expected float, found a string", msg), msg
    assert re.search(rf"p\.toml:{k_line + 1}:1: .*kk", msg), msg


def test_init_errors_and_bad_outputs_are_reported(tmp_path):
    @servoflow.block("py_bad_output")
    class BadOutput:
        inputs = {"in": 2}
        outputs = {"out": 2}
        params = {"k": 1.0}

        def output(self, t, inputs):
            return {"out": [1.0, 2.0, 3.0]}

    with pytest.raises(servoflow.RunError, match="returned `out` that has 3 elements, the port has 2"):
        servoflow.run(_pipeline(tmp_path, "py_bad_output"))

    @servoflow.block("py_bad_init")
    class BadInit:
        inputs = {"in": 2}
        outputs = {"out": 2}
        params = {"k": 1.0}

        def __init__(self):
            if self.k > 0:
                raise ValueError("k must be ≤ 0")

        def output(self, t, inputs):
            return {"out": inputs["in"]}

    with pytest.raises(servoflow.RunError, match="k must be ≤ 0"):
        servoflow.run(_pipeline(tmp_path, "py_bad_init"))


def test_state_and_declared_feedthrough_break_a_loop(tmp_path):
    @servoflow.block("py_accumulator")
    class Accumulator:
        """y_k = sum of the inputs before tick k (a discrete integrator without feedthrough)."""

        inputs = {"u": 1}
        outputs = {"y": 1}
        params = {"initial": 0.0}
        feedthrough = False

        def __init__(self):
            self.x = self.initial

        def output(self, t, inputs):
            return {"y": self.x}

        def update(self, t, inputs):
            self.x += inputs["u"][0] * self.dt

    p = tmp_path / "acc.toml"
    p.write_text(
        '[run]\ndt = 0.5\nduration = 2.0\n[blocks.a]\ntype = "py_accumulator"\ninitial = 1.0\n'
        '[blocks.g]\ntype = "gain"\nk = -1.0\n'
        '[[wire]]\nfrom = "a.y"\nto = "g.in"\n[[wire]]\nfrom = "g.out"\nto = "a.u"\n'
    )
    r = servoflow.run(p)  # a loop through a block without feedthrough needs no [[loop]]
    assert r.signals["a.y"].tolist() == [1.0, 0.5, 0.25, 0.125]


def test_declaration_errors():
    with pytest.raises(ValueError, match="built-in"):
        @servoflow.block("gain")
        class G:
            outputs = {"out": 1}

            def output(self, t, inputs):
                return {"out": 0.0}
    with pytest.raises(TypeError, match="output"):
        @servoflow.block("py_no_output")
        class N:
            outputs = {"out": 1}
    with pytest.raises(ValueError, match="feedthrough"):
        @servoflow.block("py_bad_ft")
        class F:
            inputs = {"a": 1}
            outputs = {"out": 1}
            feedthrough = {"out": ["b"]}

            def output(self, t, inputs):
                return {"out": 0.0}


def test_cost_of_a_python_block(tmp_path, record_property):
    """Per-call cost of a Python block: a 100 000-tick run with py_gain minus the same with gain."""
    n = 100_000
    rust = _pipeline(tmp_path, "gain", duration=n * 0.01, name="rust.toml")
    py = _pipeline(tmp_path, "py_gain", duration=n * 0.01, name="py.toml")
    best = {}
    for name, p in (("rust", rust), ("py", py)):
        best[name] = min(servoflow.run(p).summary["wall_time_s"] for _ in range(3))
    per_call_us = (best["py"] - best["rust"]) / n * 1e6
    record_property("python_block_us_per_call", per_call_us)
    print(f"\nPython block: {per_call_us:.2f} µs per call (100 000 ticks: {best['py']:.3f} s vs "
          f"{best['rust']:.3f} s all-Rust)")
    assert 0.0 < per_call_us < 1000.0

"""Shared fixtures: the repository root and the command-line binaries the results are compared to."""

import os
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "examples" / "python"))


def _binary(env: str, name: str) -> pathlib.Path:
    """The binary named by $ENV, else target/{release,debug}/NAME under $CARGO_TARGET_DIR or the repo."""
    if os.environ.get(env):
        return pathlib.Path(os.environ[env])
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    for profile in ("release", "debug"):
        p = target / profile / name
        if p.exists():
            return p
    pytest.fail(f"{name} not found: set ${env} or build it (scripts/test.sh does)")


@pytest.fixture(scope="session")
def root() -> pathlib.Path:
    return ROOT


@pytest.fixture(scope="session")
def cli():
    """Runs the `servoflow` command line from the repo root; returns the CompletedProcess."""
    exe = _binary("SERVOFLOW_BIN", "servoflow")

    def call(*args, check=True):
        return subprocess.run([str(exe), *map(str, args)], cwd=ROOT, check=check, capture_output=True, text=True)

    return call


@pytest.fixture(scope="session")
def kalman_cli():
    """The example's `servoflow-kalman` command line (knows `kalman_velocity_estimator`)."""
    exe = _binary("SERVOFLOW_KALMAN_BIN", "servoflow-kalman")

    def call(*args):
        return subprocess.run([str(exe), *map(str, args)], cwd=ROOT, check=True, capture_output=True, text=True)

    return call


def read_signals_csv(path):
    """signals.csv as (columns, list of float columns), parsed exactly (shortest round-trip text)."""
    import numpy as np

    lines = pathlib.Path(path).read_text().splitlines()
    columns = lines[0].split(",")
    rows = [[float(x) for x in line.split(",")] for line in lines[1:]]
    return columns, np.array(rows, dtype=np.float64).reshape(len(rows), len(columns))

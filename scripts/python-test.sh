#!/usr/bin/env bash
# Builds the Python package (python/) into a venv and runs its pytest suite (scripts/test.sh runs
# it after the cargo tests). The pytest suite compares with the command-line binaries
# `servoflow` and `servoflow-kalman`, taken from the target folder (built here when missing).
# Usage: scripts/python-test.sh [extra pytest arguments...]
set -euo pipefail
cd "$(dirname "$0")/.."

TARGET="${CARGO_TARGET_DIR:-$PWD/target}"
VENV="$TARGET/py-venv"
PYTHON="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ]; then
  "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/pip" install -q --disable-pip-version-check "maturin>=1.9.4,<2" numpy pandas pytest
# maturin is called by pip as the PEP 517 backend; it must be on PATH, and the build uses the
# shared target folder (release profile, as the CLI's `cargo build --release`).
export PATH="$VENV/bin:$PATH" CARGO_TARGET_DIR="$TARGET"
pip install -q --disable-pip-version-check --no-build-isolation --force-reinstall --no-deps python/

# The command lines the results are compared with: the debug builds that `cargo test --workspace`
# has just made (fresh), else release builds.
for bin in servoflow servoflow-kalman; do
  if [ ! -x "$TARGET/debug/$bin" ] && [ ! -x "$TARGET/release/$bin" ]; then
    cargo build --release --bin "$bin"
  fi
done
pick() { if [ -x "$TARGET/debug/$1" ]; then echo "$TARGET/debug/$1"; else echo "$TARGET/release/$1"; fi; }
export SERVOFLOW_BIN="${SERVOFLOW_BIN:-$(pick servoflow)}"
export SERVOFLOW_KALMAN_BIN="${SERVOFLOW_KALMAN_BIN:-$(pick servoflow-kalman)}"
pytest -q -p no:cacheprovider python/tests "$@"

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
# The wheel is built by maturin (run in python/, where its pyproject.toml is) in the shared target
# folder with the dev profile, so it reuses the dependencies `cargo test --workspace` has just built
# (the dev and test profiles build them alike) and recompiles only the workspace crates; then it is
# installed as a user's `pip install` would. (`pip install python/`, the README's install, builds
# the same wheel with the release profile.)
export PATH="$VENV/bin:$PATH" CARGO_TARGET_DIR="$TARGET"
rm -rf "$TARGET/py-wheel"
(cd python && maturin build -q --profile dev --auditwheel skip --interpreter "$VENV/bin/python" --out "$TARGET/py-wheel")
pip install -q --disable-pip-version-check --force-reinstall --no-deps "$TARGET"/py-wheel/servoflow-*.whl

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

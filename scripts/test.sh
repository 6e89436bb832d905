#!/usr/bin/env bash
# The test command of the README and of CI: installs the Debian packages the build needs (only
# when missing), runs every test of the workspace (unit, integration, doc tests), then builds the
# Python package (python/, maturin, release profile) into a virtual environment and runs its
# pytest suite against the command-line binaries the cargo tests just built.
# Dev profile for cargo test: the dependencies are still optimised ([profile.dev.package."*"]
# opt-level = 2). The venv is ${CARGO_TARGET_DIR:-target}/py-venv; maturin, numpy, pandas and
# pytest come from the Python package index (pip's cache makes later runs quick).
# Usage: scripts/test.sh [extra cargo test arguments...]
#        SERVOFLOW_SKIP_PYTHON=1 scripts/test.sh   # cargo tests only
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install-deps.sh
cargo test --workspace "$@"

if [ "${SERVOFLOW_SKIP_PYTHON:-0}" = 1 ]; then
  exit 0
fi
scripts/python-test.sh

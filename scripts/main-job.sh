#!/usr/bin/env bash
# The main job: scenario R1 with the proposed controller and with the classical IBVS baseline.
# Installs the Debian packages the build needs (only when missing), then builds in release mode and
# writes runs/r1-proposed/ and runs/r1-classical/ (summary.json, signals.csv, pipeline.toml, plots).
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install-deps.sh
cargo run --release -- run pipelines/r1.toml --out runs/r1-proposed
cargo run --release -- run pipelines/r1.toml --variant classical --out runs/r1-classical

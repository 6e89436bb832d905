#!/usr/bin/env bash
# The main job: the paper's experiment on scenario R1 with the image chain (software camera →
# dot tracker → Lucas–Kanade flow → FOE), every variant compared (classical, proposed, no_foe,
# constant_depth, no_compensation, ideal), then the proposed scheme alone with its figures.
# Installs the Debian packages the build needs (only when missing), builds in release mode, writes
# runs/paper-ablation/ (ablation.csv, ablation.md, error_norms.png, one folder per variant) and
# runs/paper-proposed/ (summary.json, signals.csv, pipeline.toml, error/depth/velocity/path plots).
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install-deps.sh
cargo build --release
target/release/servoflow ablate pipelines/paper.toml --out runs/paper-ablation
target/release/servoflow run pipelines/paper.toml --variant proposed --out runs/paper-proposed

#!/usr/bin/env bash
# The test command of the README and of CI: installs the Debian packages the build needs (only
# when missing), then runs every test of the workspace (unit, integration, doc tests).
# Dev profile: the dependencies are still optimised ([profile.dev.package."*"] opt-level = 2).
# Usage: scripts/test.sh [extra cargo test arguments...]
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/install-deps.sh
cargo test --workspace "$@"

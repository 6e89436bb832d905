#!/usr/bin/env bash
# Installs the Debian packages servoflow's build needs (system OpenCV for the `opencv` crate,
# clang/libclang for its binding generator, pkg-config; python3-venv for the Python package's
# build and tests), only when they are missing.
# Idempotent: a second run does nothing. Used by the README's commands and by .ci/run.
set -euo pipefail

PACKAGES=(libopencv-dev clang libclang-dev pkg-config python3-venv)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

echo "install-deps: installing ${missing[*]}" >&2
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "install-deps: done" >&2

#!/usr/bin/env bash
# Fuzzes the pipeline loader with cargo-fuzz (libFuzzer; needs a nightly toolchain).
# Usage: scripts/fuzz.sh [SECONDS]   (default 600). Not run by CI.
# Seeds the corpus with every pipeline in pipelines/ and tests/; crashes land in fuzz/artifacts/.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-600}"

if ! rustup toolchain list | grep -q '^nightly'; then
  rustup toolchain install nightly --profile minimal
fi
if ! cargo +nightly fuzz --version >/dev/null 2>&1; then
  cargo +nightly install cargo-fuzz --locked
fi

corpus=fuzz/corpus/pipeline_loader
mkdir -p "$corpus"
for dir in pipelines tests; do
  [ -d "$dir" ] || continue
  find "$dir" -name '*.toml' -type f | while read -r f; do
    cp "$f" "$corpus/seed-$(echo "$f" | tr '/' '_')"
  done
done

cargo +nightly fuzz run pipeline_loader "$corpus" -- -max_total_time="$seconds" -max_len=8192 -timeout=10

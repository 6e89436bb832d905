#!/usr/bin/env bash
# Builds the ViSP 3.5 reference programs and regenerates every trace in tests/data/visp/.
# Needs Debian's libvisp-dev (ViSP 3.5.0) and g++; the Rust tests never need them (the traces are stored).
#   scripts/visp-reference/make-traces.sh           build, regenerate, validate against the shared traces
#   scripts/visp-reference/make-traces.sh --bench   also time vpServo::computeControlLaw (4 points, CURRENT)
# Validation: the programs re-make the four shared traces (spec/traces_4pts) as *_check.csv; the script fails
# unless they are byte-identical to the shared files (the arm check on the shared columns), then drops them.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
out="$repo/tests/data/visp"
shared="${SHARED_TRACES:-/work/shared/spec/traces_4pts}"
build="${BUILD_DIR:-$(mktemp -d)}"
export OMP_NUM_THREADS=1

pkg-config --exists visp || { echo "ViSP not found: apt-get install -y libvisp-dev" >&2; exit 1; }
echo "ViSP $(pkg-config --modversion visp), build dir $build"
flags="$(pkg-config --cflags --libs visp)"
for prog in four_points arm bench; do
  # shellcheck disable=SC2086
  g++ -O2 -Wall -o "$build/$prog" "$here/$prog.cpp" $flags
done

mkdir -p "$out"
rm -f "$out"/*.csv
"$build/four_points" "$out"
"$build/arm" "$out"

check() { # generated shared
  local gen="$1" ref="$2" ncol
  ncol="$(head -1 "$ref" | tr ',' '\n' | wc -l)"
  if cmp -s <(cut -d, -f1-"$ncol" "$gen") "$ref"; then
    echo "validated: $(basename "$gen") == $(basename "$ref") (byte-identical, $ncol columns)"
  else
    echo "MISMATCH: $gen vs $ref" >&2
    exit 1
  fi
}
if [ -d "$shared" ]; then
  for t in current desired mean; do check "$out/tut_${t}_check.csv" "$shared/tut_$t.csv"; done
  check "$out/arm_tut_current_check.csv" "$shared/arm_tut_current.csv"
  cp "$shared"/tut_current.csv "$shared"/tut_desired.csv "$shared"/tut_mean.csv "$shared"/arm_tut_current.csv "$out/"
  chmod u+w "$out"/*.csv
else
  echo "shared traces not found at $shared: not validated" >&2
fi
rm -f "$out"/*_check.csv

if [ "${1:-}" = "--bench" ]; then
  "$build/bench" 300000 7
fi
du -ch "$out"/*.csv | tail -1

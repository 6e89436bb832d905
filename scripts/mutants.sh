#!/usr/bin/env bash
# Scoped, time-bounded mutation testing with cargo-mutants (not run in CI: far too slow on 2 cores).
#
#   scripts/mutants.sh CRATE FILE [FILE...]
#   e.g. scripts/mutants.sh servoflow-ibvs crates/servoflow-ibvs/src/disturbance_observer.rs
#
# Each mutant is tested with the crate's OWN tests only (`cargo test -p CRATE`: its unit tests and
# its tests/*.rs, without doc tests), as docs/mutation-testing.md reports them. Environment:
#   MUTANTS_JOBS     parallel jobs (default 1: the machine is shared)
#   MUTANTS_TIMEOUT  seconds per test run of one mutant (default 60)
#   MUTANTS_OUT      output folder (default target/mutants/CRATE); mutants.out/ lands inside it
#   MUTANTS_EXTRA    extra cargo-mutants arguments (e.g. "--shard 0/4 --sharding round-robin")
#   MUTANTS_EXCLUDE_RE  a regex of mutant names not to run (cargo-mutants --exclude-re)
#   MUTANTS_TESTS    the cargo test target arguments (default "--lib --tests"; e.g. "--lib --test
#                    behaviour": fewer test binaries to build per mutant, a lower bound of the score)
#   MUTANTS_IN_PLACE=1  mutate this tree in place (cargo-mutants --in-place) and build in
#                    $CARGO_TARGET_DIR, so no copy of the tree and no cold baseline build: run it
#                    in a worktree used only for this (`git worktree add --detach DIR BRANCH`), with
#                    its own target dir, and never edit that tree while it runs (each mutant is
#                    written into the source files and restored after). --jobs does not apply.
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: $0 CRATE FILE [FILE...]" >&2
    exit 2
fi
crate=$1
shift
if ! cargo mutants --version >/dev/null 2>&1; then
    cargo install --locked cargo-mutants
fi
files=()
for f in "$@"; do
    [ -f "$f" ] || { echo "$0: no file $f" >&2; exit 2; }
    files+=(--file "$f")
done
out=${MUTANTS_OUT:-target/mutants/$crate}
mkdir -p "$out"
if [ "${MUTANTS_IN_PLACE:-0}" = 1 ]; then
    if [ -n "$(git status --porcelain --untracked-files=no)" ]; then
        echo "$0: MUTANTS_IN_PLACE needs a clean tree (mutants are written into it)" >&2
        exit 2
    fi
    mode=(--in-place)
else
    # cargo-mutants builds in its own copy of the tree: a shared CARGO_TARGET_DIR would make
    # every mutant rebuild over the others' artefacts.
    unset CARGO_TARGET_DIR
    mode=(--jobs "${MUTANTS_JOBS:-1}")
fi
if [ -n "${MUTANTS_EXCLUDE_RE:-}" ]; then
    mode+=(--exclude-re "$MUTANTS_EXCLUDE_RE")
fi
start=$(date +%s)
set +e
# shellcheck disable=SC2086
cargo mutants -p "$crate" "${files[@]}" "${mode[@]}" \
    --timeout "${MUTANTS_TIMEOUT:-60}" --build-timeout 900 --output "$out" \
    ${MUTANTS_EXTRA:-} -- ${MUTANTS_TESTS:---lib --tests}
rc=$?
set -e
echo "cargo-mutants exit $rc after $(($(date +%s) - start)) s; results in $out/mutants.out/"
for k in caught missed timeout unviable; do
    printf '%-9s %s\n' "$k" "$(wc -l <"$out/mutants.out/$k.txt" 2>/dev/null || echo 0)"
done
# 0: all caught; 2: some missed; 3: some timed out. Those are results, not failures of the script.
case $rc in 0 | 2 | 3) exit 0 ;; *) exit $rc ;; esac

#!/usr/bin/env bash
# Mutation testing of the core (bench/records/mutation.md): mutmut 2's mutants of the Python modules, each run against
# the fast tests that cover its module (bench/mutation_run.py), and cargo-mutants on the verifier's checks.
#
#   bench/mutation.sh [module ...]            # default: every module of bench/mutation_run.py's TESTS
#   MUTATION_REF=<commit> bench/mutation.sh   # mutate and test that commit's tree instead of the working tree
#   RUST=1 bench/mutation.sh                  # also cargo-mutants on verify/src/checks.rs and ops.rs (~1 h)
#
# Needs `pip install mutmut==2.5.1` in the venv (not a dependency of the project) and, for RUST=1,
# `cargo install cargo-mutants`. The modules are mutated in a copy of the tree in $MUTATION_DIR (default: a new
# temporary folder), never in the checkout; the results are $MUTATION_DIR/mutants.json, one record per mutant,
# summed per module by bench/mutation_summary.py. On 2 cores the Python modules take about 30 minutes.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
PY=${PY:-$ROOT/.venv/bin/python}
WORK=${MUTATION_DIR:-$(mktemp -d -t symrl-mutation.XXXX)}
mkdir -p "$WORK"
if [ -n "${MUTATION_REF:-}" ]; then
  (cd "$ROOT" && git archive "$MUTATION_REF" symrl tests tasks pyproject.toml) | tar -xf - -C "$WORK"
else
  (cd "$ROOT" && git ls-files -co --exclude-standard -- symrl tests tasks pyproject.toml | tar -cf - -T -) \
      | tar -xf - -C "$WORK"
fi
cp "$ROOT"/symrl/_verify*.so "$WORK/symrl/"
export SYMRL_JAX_CACHE=$WORK/.jaxcache  # mutated programs stay out of the shared compilation cache

(cd "$WORK" && "$PY" "$ROOT/bench/mutation_run.py" --out "$WORK/mutants.json" "$@")
"$PY" "$ROOT/bench/mutation_summary.py" "$WORK/mutants.json"

if [ "${RUST:-0}" = 1 ]; then
  # In a copy of the tree with the checkout's target/ (its dependency builds), mutated in place there; the
  # dev profile (an incremental rebuild of verify, seconds). First every test binary but tests/qp.rs (20 s
  # of clarabel solves a mutant), then the mutants that survived, against all of them (`--iterate`).
  RUST_DIR=$WORK/rust
  mkdir -p "$RUST_DIR"
  (cd "$ROOT" && git ls-files -co --exclude-standard | tar -cf - -T -) | tar -xf - -C "$RUST_DIR"
  # verify's own artifacts go: their dep-info names the checkout's sources, whose unchanged mtimes would
  # pass every mutated build off as fresh (each mutant then "survives" on the unmutated binaries)
  if [ -d "$ROOT/target" ]; then cp -r "$ROOT/target" "$RUST_DIR/" && (cd "$RUST_DIR" && cargo clean -q -p verify); fi
  files=(-f verify/src/checks.rs -f verify/src/ops.rs)
  tests=(--lib)
  for t in "$RUST_DIR"/verify/tests/*.rs; do
    t=$(basename "$t" .rs)
    [ "$t" = qp ] || tests+=(--test "$t")
  done
  (cd "$RUST_DIR" && cargo mutants --in-place --shuffle "${files[@]}" -o "$WORK" -- "${tests[@]}" || true)
  (cd "$RUST_DIR" && cargo mutants --in-place --iterate "${files[@]}" -o "$WORK" || true)
  cat "$WORK/mutants.out/missed.txt"
fi
echo "results in $WORK"

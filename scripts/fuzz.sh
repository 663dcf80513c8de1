#!/usr/bin/env bash
# Coverage-guided fuzzing (cargo-fuzz, libFuzzer) of every input decoder,
# each target for a bounded time; the corpus is kept between runs, so each
# run starts where the last stopped. A crash fails the run and leaves its
# input in fuzz/artifacts/<target>/.
#
#   ./scripts/fuzz.sh                   # 20 s per target (the test command)
#   DATCOS_FUZZ_SECONDS=3600 ./scripts/fuzz.sh json_messages   # longer, one target
#
# cargo-fuzz needs nightly compiler flags; on the stable toolchain it runs
# with RUSTC_BOOTSTRAP=1. It is installed once beside the build cache.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/target-dir.sh
seconds=${DATCOS_FUZZ_SECONDS:-20}
tools="$CARGO_TARGET_DIR/tools"
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(can_frames candump_lines json_messages thresholds)
if [ ! -x "$tools/bin/cargo-fuzz" ]; then
  CARGO_TARGET_DIR="$tools/build" cargo install --locked --quiet cargo-fuzz@0.13.2 --root "$tools"
  rm -rf "$tools/build"
fi
export PATH="$tools/bin:$PATH" RUSTC_BOOTSTRAP=1
export CARGO_TARGET_DIR="$CARGO_TARGET_DIR/fuzz"
corpora="$CARGO_TARGET_DIR/corpus"
cd fuzz
table=$(mktemp)
for target in "${targets[@]}"; do
  corpus="$corpora/$target"
  mkdir -p "$corpus"
  # A real log's lines seed the candump target.
  if [ "$target" = candump_lines ] && [ -z "$(ls -A "$corpus")" ]; then
    head -n 40 ../tests/data/braking.candump >"$corpus/braking-head"
  fi
  log=$(mktemp)
  if ! cargo fuzz run -O "$target" "$corpus" -- -max_total_time="$seconds" >"$log" 2>&1; then
    tail -n 40 "$log"
    echo "fuzz target $target failed: its input is in fuzz/artifacts/$target/"
    exit 1
  fi
  runs=$(sed -n 's/^Done \([0-9]*\) runs.*/\1/p' "$log")
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  printf '  %-14s %10s inputs in %3s s, %5s coverage points, corpus of %s\n' \
    "$target" "$runs" "$seconds" "${cov:-?}" "$(ls "$corpus" | wc -l)" >>"$table"
  rm -f "$log"
done
echo "inputs tried (cargo-fuzz):"
cat "$table"
rm -f "$table"

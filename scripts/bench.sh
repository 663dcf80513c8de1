#!/usr/bin/env bash
# Every figure of BENCHMARKS.md, measured again, in one run:
#
#   ./scripts/bench.sh                 # everything (about 80 minutes: the memory run is an hour)
#   ./scripts/bench.sh core server     # some parts: core agent server league web review memory eval status-rate
#   ./scripts/bench.sh soak            # a 4-hour tournament day, not part of the default run
#   DATCOS_SOAK_HOURS=0.5 DATCOS_SOAK_MATCH_MIN=4 DATCOS_SOAK_BREAK_MIN=2 ./scripts/bench.sh soak
#   DATCOS_SOAK_JOINED=1 DATCOS_SOAK_RESTART_MIN=30 ./scripts/bench.sh soak   # joined to zenohd
#   DATCOS_BENCH_MINUTES=10 ./scripts/bench.sh memory
#
# The output (also kept in $CARGO_TARGET_DIR/bench-latest.txt) holds each
# part's table under its heading. Timed figures move with the machine's
# load; the instruction counts do not.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/target-dir.sh
parts=("$@")
[ ${#parts[@]} -gt 0 ] || parts=(core agent server league web review memory eval status-rate)
out="$CARGO_TARGET_DIR/bench-latest.txt"
exec > >(tee "$out") 2>&1

heading() { printf '\n## %s\n\n' "$*"; }
./scripts/build-web.sh >/dev/null
cargo build --release --locked -q -p datcos-server -p datcos-agent

for part in "${parts[@]}"; do
  case $part in
    core)
      heading "datcos-core: per wheel sample (criterion)"
      cargo bench --locked -q -p datcos-core --bench pipeline 2>&1 | grep -E "^per_wheel_sample|time:|thrpt:"
      heading "datcos-core: instructions per wheel sample (callgrind)"
      cargo build --profile node --locked -q -p datcos-core --example per_sample
      scripts/bench/callgrind.sh "$CARGO_TARGET_DIR/node/examples/per_sample"
      heading "datcos-core: where a sample's instructions go (callgrind, by source file and line)"
      scripts/bench/callgrind_lines.py "$CARGO_TARGET_DIR/node/examples/per_sample" 25
      ;;
    agent)
      heading "datcos-agent: wire, loop jitter, CPU and memory over the match"
      cargo bench --locked -q -p datcos-agent --bench wire -- 120
      ;;
    server)
      heading "datcos-server: ingest beside the raw mcap writer, event to WebSocket"
      cargo bench --locked -q -p datcos-server --bench ingest
      # Joined to a stock router: zenohd and the Python recorder's packages
      # come from setup.sh, which cargo bench does not run.
      ./scripts/setup.sh zenohd venv >/dev/null
      heading "the server joined to a stock zenohd, beside its embedded router and a Python recorder"
      "$CARGO_TARGET_DIR/python-venv/bin/python" scripts/bench/joined.py --bin "$CARGO_TARGET_DIR/release" \
        --zenohd "$CARGO_TARGET_DIR/tools/bin/zenohd" --python "$CARGO_TARGET_DIR/python-venv/bin/python"
      ;;
    web)
      heading "the dashboard in headless Chromium: frame rate, event to page"
      cargo build --locked -q -p datcos-server
      (cd web && CHROMIUM="$(command -v chromium)" npm test --silent 2>&1 | grep -E "^\| " || true)
      ;;
    league)
      ./scripts/setup.sh zenohd venv >/dev/null
      heading "a league on one coach machine: 5, 20 and 50 robots, dashboard and Foxglove connected, medians of 3"
      "$CARGO_TARGET_DIR/python-venv/bin/python" scripts/bench/league.py \
        --bin "$CARGO_TARGET_DIR/release" --robots 5,20,50 --seconds 45 --runs 3
      ;;
    review)
      heading "datcos-server review: one hour of a 5-robot match"
      cargo bench --locked -q -p datcos-server --bench review
      ;;
    memory)
      heading "memory of each process over a match (${DATCOS_BENCH_MINUTES:-60} min, 5 robots)"
      python3 scripts/bench/memory.py --bin "$CARGO_TARGET_DIR/release" --robots 5 \
        --minutes "${DATCOS_BENCH_MINUTES:-60}"
      ;;
    eval)
      heading "detection quality and traction control on the simulator"
      for args in "--random 300 --split test" "--random 300 --split train" "" \
        "--seed 100 --seed 101 --seed 102 --seed 103 --seed 104"; do
        echo "### eval $args"
        # shellcheck disable=SC2086 # the flags are words
        cargo run --release --locked -q -p datcos-agent -- eval $args
      done
      ;;
    status-rate)
      heading "detection quality by the motor controllers' status rate (held-out split)"
      for args in "" "--controller vesc --status-rate 1000" "--controller vesc --status-rate 500" \
        "--controller vesc --status-rate 200" "--controller odrive --status-rate 1000" \
        "--controller odrive --status-rate 500" "--controller odrive --status-rate 200"; do
        echo "### eval --random 300 --split test $args"
        # shellcheck disable=SC2086 # the flags are words
        cargo run --release --locked -q -p datcos-agent -- eval --random 300 --split test $args
      done
      ;;
    soak)
      # DATCOS_SOAK_JOINED=1: the server joined to a stock zenohd, which is the router restarted.
      joined=()
      if [ -n "${DATCOS_SOAK_JOINED:-}" ]; then
        ./scripts/setup.sh zenohd >/dev/null
        joined=(--zenohd "$CARGO_TARGET_DIR/tools/bin/zenohd")
      fi
      ./scripts/setup.sh venv >/dev/null
      heading "a tournament day (${DATCOS_SOAK_HOURS:-4} h): matches, breaks, rotations, thresholds changes, router restarts"
      "$CARGO_TARGET_DIR/python-venv/bin/python" scripts/bench/soak.py --bin "$CARGO_TARGET_DIR/release" \
        --hours "${DATCOS_SOAK_HOURS:-4}" --match-min "${DATCOS_SOAK_MATCH_MIN:-10}" \
        --break-min "${DATCOS_SOAK_BREAK_MIN:-5}" --restart-min "${DATCOS_SOAK_RESTART_MIN:-60}" "${joined[@]}"
      ;;
    *) echo "unknown part '$part': core agent server league web review memory eval status-rate soak"; exit 2 ;;
  esac
done
echo; echo "kept in $out"

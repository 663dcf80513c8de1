#!/usr/bin/env bash
# Instructions per wheel sample of the core pipeline and the baseline,
# counted by valgrind's callgrind: the same figure on a quiet or a busy
# machine. Each variant runs over the benchmarks' one-second trace 1 and 11
# times; the difference over 10,000 samples leaves out set-up and start.
#
#   scripts/bench/callgrind.sh PER_SAMPLE_BINARY
set -euo pipefail
binary=$1
command -v valgrind >/dev/null || { echo "valgrind is needed (apt-get install valgrind)"; exit 1; }
count() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$binary" "$1" "$2" 2>&1 |
    sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
echo "| variant | instructions per sample | vs. baseline |"
echo "|---|---|---|"
base=""
for variant in baseline pipeline no_ground_speed; do
  one=$(count "$variant" 1) eleven=$(count "$variant" 11)
  per=$(( (eleven - one) / 10000 ))
  [ -n "$base" ] || base=$per
  printf '| %s | %d | %sx |\n' "$variant" "$per" "$(awk -v a="$per" -v b="$base" 'BEGIN { printf "%.0f", a / b }')"
done

#!/usr/bin/env bash
# The example configurations in deploy/zenoh/examples/, made by
# make-config.py for team `datcos` (robots r1-r5) with its TLS files in
# /etc/datcos/tls, and a venue of two teams. `--check` compares instead of
# writing (the test command runs it).
set -euo pipefail
cd "$(dirname "$0")"
tls=/etc/datcos/tls robots=r1,r2,r3,r4,r5
make() { ./make-config.py "$@"; }
declare -A examples=(
  [coach.json5]="coach --team datcos --robots $robots --tls $tls"
  [server.json5]="server --team datcos --tls $tls"
  [robot-r1.json5]="robot --team datcos --name r1 --tls $tls"
  [venue.json5]="venue --teams datcos,rivals --tls $tls"
  [team-router.json5]="team-router --team datcos --robots $robots --tls $tls --venue tls/10.0.0.1:7447"
)
status=0
for name in "${!examples[@]}"; do
  # shellcheck disable=SC2086
  made=$(make ${examples[$name]})
  if [ "${1:-}" = "--check" ]; then
    if ! diff -u "examples/$name" <(echo "$made") >/dev/null; then
      echo "deploy/zenoh/examples/$name differs from make-config.py's output: run deploy/zenoh/make-examples.sh"
      status=1
    fi
  else
    echo "$made" >"examples/$name"
  fi
done
[ "${1:-}" = "--check" ] && [ $status -eq 0 ] && echo "deploy/zenoh/examples: as make-config.py makes them"
exit $status

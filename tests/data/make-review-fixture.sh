#!/usr/bin/env bash
# Regenerates tests/data/review-match.mcap: a 2-robot `datcos-server demo`
# recorded for about 20 s, with one team thresholds change half-way (so the
# audit channel and a second attachment are in it). Needs a built server.
set -euo pipefail
cd "$(dirname "$0")/../.."
server="${CARGO_TARGET_DIR:-target}/debug/datcos-server"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
echo "fixture-token" > "$work/token"
"$server" demo --robots 2 --http 127.0.0.1:18181 --zenoh-listen tcp/127.0.0.1:17171 \
  --token-file "$work/token" --state-dir "$work/state" --record-dir "$work/rec" >/dev/null 2>&1 &
pid=$!
sleep 10
set_json=$(curl -sf http://127.0.0.1:18181/api/v1/thresholds | python3 -c 'import json,sys; t=json.load(sys.stdin); t["events"]["slip_index_on"]=0.35; print(json.dumps(t))')
curl -sf -X PUT -H "authorization: Bearer fixture-token" -H "content-type: application/json" \
  -d "$set_json" http://127.0.0.1:18181/api/v1/thresholds >/dev/null
sleep 10
kill -TERM "$pid"
wait "$pid" || true
cp "$work"/rec/*.mcap tests/data/review-match.mcap
ls -l tests/data/review-match.mcap

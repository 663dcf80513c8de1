#!/usr/bin/env bash
# schemathesis (PyPI) against the OpenAPI document of a running 2-robot demo:
# every operation with generated valid and invalid input, with the write
# token. Checks: no 500 (and no panic, which would be one), responses that
# match the document. Bounded by examples per operation.
#
#   tests/api/schemathesis.sh SERVER_BINARY SCHEMATHESIS_BINARY [EXAMPLES]
set -euo pipefail
server=$1 schemathesis=$2 examples=${3:-${DATCOS_SCHEMATHESIS_EXAMPLES:-60}}
work=$(mktemp -d)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$server" demo --robots 2 --http 127.0.0.1:0 --zenoh-listen "tcp/127.0.0.1:$port" \
  --record-dir "$work/recordings" --state-dir "$work/state" >"$work/stdout" 2>"$work/server.log" &
pid=$!
trap 'kill $pid 2>/dev/null; wait $pid 2>/dev/null; rm -rf "$work"' EXIT
for _ in $(seq 100); do grep -q "http://" "$work/stdout" 2>/dev/null && break; sleep 0.2; done
base=$(grep -o 'http://[^ ]*' "$work/stdout" | head -1)
base=${base%/}
sleep 3 # the robots online, so robot paths have data
cd "$work" # schemathesis keeps its cache in the working directory
"$schemathesis" run "$base/api/v1/openapi.json" \
  --url "$base" \
  --checks not_a_server_error,status_code_conformance,content_type_conformance,response_schema_conformance \
  --max-examples "$examples" --seed 1 --request-timeout 30 \
  -H "Authorization: Bearer $(cat "$work/state/token")" \
  --no-color
if ! kill -0 $pid 2>/dev/null; then
  echo "the server died under schemathesis:"; tail -20 "$work/server.log"; exit 1
fi
if grep -q "panicked" "$work/server.log"; then
  echo "the server panicked:"; grep -A5 panicked "$work/server.log"; exit 1
fi
echo "schemathesis: the server is still serving; no panic in its log"

#!/usr/bin/env bash
# The main job: the dashboard built, then `datcos-server demo` (the server,
# its embedded Zenoh router and five simulated robots; dashboard on
# http://127.0.0.1:8080/). Extra arguments go to the demo (`--robots 3`).
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/target-dir.sh
./scripts/build-web.sh
exec cargo run --release --locked -p datcos-server -- demo "$@"

#!/usr/bin/env bash
# The whole datcos test suite: formatting, lints, the purity of the algorithm
# crates, every Rust test, the third-party Python clients, and the dashboard
# in headless Chromium. Installs what it needs (npm packages, a Python
# virtualenv, Debian's chromium); safe to run on a fresh machine.
set -euo pipefail
cd "$(dirname "$0")/.."

. scripts/target-dir.sh
export CARGO_TERM_COLOR=never

step() { printf '\n==> %s\n' "$*"; }

step "format"
cargo fmt --all --check

step "lints"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "purity: datcos-core and datcos-sim depend on no I/O crate"
io_crates='^(tokio|zenoh|axum|hyper|socketcan|mcap|mio|reqwest)([-_][a-z_-]+)? v'
for crate in datcos-core datcos-sim; do
  if cargo metadata --format-version 1 --no-deps --locked | grep -q "\"name\":\"$crate\""; then
    found=$(cargo tree --locked -p "$crate" -e normal --prefix none | grep -E "$io_crates" | sort -u || true)
    if [ -n "$found" ]; then
      echo "$crate must stay pure, but depends on:"; echo "$found"; exit 1
    fi
    echo "$crate: no I/O crate in its tree"
  fi
done

step "dashboard: npm packages and the build the server embeds"
./scripts/build-web.sh

step "tests"
cargo test --workspace --locked

step "third-party clients: eclipse-zenoh for Python reads the agent"
venv="$CARGO_TARGET_DIR/python-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check -r tests/python/requirements.txt
cargo build --locked -p datcos-agent
"$venv/bin/python" tests/python/agent_payloads.py "$CARGO_TARGET_DIR/debug/datcos-agent"

step "third-party clients: the Python mcap library reads a recording of the demo"
"$venv/bin/python" tests/python/mcap_channels.py

step "browser tests: the dashboard in Debian's headless Chromium against a demo"
if ! command -v chromium >/dev/null; then
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium >/dev/null
fi
cargo build --locked -p datcos-server
(cd web && CHROMIUM="$(command -v chromium)" npm test --silent)

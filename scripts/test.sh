#!/usr/bin/env bash
# The whole datcos test suite: formatting, lints, the purity of the algorithm
# crates, every Rust test, the bounded fuzz runs, the third-party Python
# clients, schemathesis against the API, the multi-host fault harness, and
# the dashboard in headless Chromium. Installs what it needs (npm packages, a
# Python virtualenv, the stock zenohd, Debian's chromium); safe to run on a
# fresh machine. DATCOS_FUZZ_SECONDS, PROPTEST_CASES and
# DATCOS_SCHEMATHESIS_EXAMPLES lengthen the fuzz runs.
set -euo pipefail
cd "$(dirname "$0")/.."

. scripts/target-dir.sh
export CARGO_TERM_COLOR=never

step() { printf '\n==> %s\n' "$*"; }

step "format"
cargo fmt --all --check
cargo fmt --manifest-path fuzz/Cargo.toml --check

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

step "layers: the coach binary without its demo links neither the agent nor SocketCAN"
cargo check --locked -q -p datcos-server --no-default-features --bin datcos-server
found=$(cargo tree --locked -p datcos-server --no-default-features -e normal --prefix none |
  grep -E '^(datcos-agent|socketcan) v' | sort -u || true)
if [ -n "$found" ]; then
  echo "datcos-server without demo must not depend on:"; echo "$found"; exit 1
fi
echo "datcos-server --no-default-features: no agent, no SocketCAN"

step "deploy: the example Zenoh configurations are the scripts' output; the systemd units"
deploy/zenoh/make-examples.sh --check
deploy/systemd/check.sh

step "dashboard: npm packages and the build the server embeds"
./scripts/build-web.sh

step "tests"
cargo test --workspace --locked

step "fuzzing (cargo-fuzz): every input decoder for ${DATCOS_FUZZ_SECONDS:-20} s; DATCOS_FUZZ_SECONDS=N for longer"
./scripts/fuzz.sh

step "third-party clients: eclipse-zenoh for Python reads the agent"
venv="$CARGO_TARGET_DIR/python-venv"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check -r tests/python/requirements.txt
cargo build --locked -p datcos-agent -p datcos-server
"$venv/bin/python" tests/python/agent_payloads.py "$CARGO_TARGET_DIR/debug/datcos-agent"

step "third-party clients: the Python mcap library reads a recording of the demo"
"$venv/bin/python" tests/python/mcap_channels.py

step "schemathesis against the OpenAPI document of a running server: no 500, no panic"
tests/api/schemathesis.sh "$CARGO_TARGET_DIR/debug/datcos-server" "$venv/bin/schemathesis"

sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
zenoh_version=$(awk '/^name = "zenoh"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
tools="$CARGO_TARGET_DIR/tools"
step "the stock zenohd $zenoh_version (the version the project pins), installed once"
if ! "$tools/bin/zenohd" --version 2>/dev/null | grep -q "zenohd v$zenoh_version "; then
  CARGO_TARGET_DIR="$tools/build" cargo install --locked --quiet --root "$tools" "zenohd@$zenoh_version"
  rm -rf "$tools/build"
fi
# The harness makes the team's certificates with openssl.
if ! command -v openssl >/dev/null; then
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq openssl >/dev/null
fi

step "multi-host faults: namespaces (or loopback), TLS and access control, five faults, a venue"
$sudo "$venv/bin/python" tests/faults/harness.py --bin "$CARGO_TARGET_DIR/debug" --zenohd "$tools/bin/zenohd"

step "browser tests: the dashboard in Debian's headless Chromium against a demo"
if ! command -v chromium >/dev/null; then
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq chromium >/dev/null
fi
(cd web && CHROMIUM="$(command -v chromium)" npm test --silent)

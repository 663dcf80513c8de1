#!/usr/bin/env bash
# The whole datcos test suite, in stages:
#
#   ./scripts/test.sh                  # every stage, in this order
#   ./scripts/test.sh clippy rust      # some of them
#
#   fmt      formatting of the workspace and the fuzz targets
#   clippy   lints, warnings denied (clippy's incompatible_msrv holds the
#            standard library to the declared rust-version)
#   purity   datcos-core and datcos-sim link no I/O crate; datcos-core builds
#            no_std (host, and thumbv7em-none-eabihf when rustup can add it);
#            crates depend on each other along the flow only; the coach binary
#            without its demo links neither the agent nor SocketCAN; the
#            deploy examples are the scripts' output
#   rust     the dashboard build the server embeds, then every Rust test
#   docs     the documentation, warnings (broken intra-doc links) denied;
#            every crate declares the workspace's rust-version
#   fuzz     every input decoder under cargo-fuzz (DATCOS_FUZZ_SECONDS, 20)
#   python   third-party Python clients (eclipse-zenoh, mcap, python-can) and
#            schemathesis against the running server's OpenAPI document
#   faults   the multi-host fault harness: namespaces, TLS, access control
#   browser  the dashboard in Debian's headless Chromium against a demo
#
# Host pieces (npm packages, the Python virtualenv, the stock zenohd,
# openssl, Debian's chromium) are installed by scripts/setup.sh when a stage
# needs them; safe to run on a fresh machine. PROPTEST_CASES and
# DATCOS_SCHEMATHESIS_EXAMPLES lengthen the property and API fuzz runs.
set -euo pipefail
cd "$(dirname "$0")/.."

. scripts/target-dir.sh
export CARGO_TERM_COLOR=never

all=(fmt clippy purity rust docs fuzz python faults browser)
step() { printf '\n==> %s\n' "$*"; }
sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"
venv="$CARGO_TARGET_DIR/python-venv"

stage_fmt() {
  step "format"
  cargo fmt --all --check
  cargo fmt --manifest-path fuzz/Cargo.toml --check
}

stage_clippy() {
  step "lints"
  cargo clippy --workspace --all-targets --locked -- -D warnings
}

stage_purity() {
  step "purity: datcos-core and datcos-sim depend on no I/O crate"
  local io_crates='^(tokio|zenoh|axum|hyper|socketcan|mcap|mio|reqwest)([-_][a-z_-]+)? v' crate found
  for crate in datcos-core datcos-sim; do
    found=$(cargo tree --locked -p "$crate" -e normal --prefix none | grep -E "$io_crates" | sort -u || true)
    if [ -n "$found" ]; then
      echo "$crate must stay pure, but depends on:"; echo "$found"; exit 1
    fi
    echo "$crate: no I/O crate in its tree"
  done

  step "no_std: the node code of datcos-core without std, for the host and the Cortex-M4F"
  cargo clippy --locked -q -p datcos-core --no-default-features -- -D warnings
  echo "datcos-core --no-default-features: builds no_std, lints clean"
  scripts/setup.sh thumbv7em
  if rustup target list --installed 2>/dev/null | grep -qx thumbv7em-none-eabihf; then
    cargo build --locked -q --release -p datcos-core --no-default-features --target thumbv7em-none-eabihf
    echo "datcos-core --no-default-features --target thumbv7em-none-eabihf: builds"
  else
    echo "thumbv7em-none-eabihf is not installed and rustup could not add it: the host no_std build stands alone"
  fi

  step "layers: every crate depends on ours only along the data flow"
  python3 scripts/checks/layers.py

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
}

stage_rust() {
  step "dashboard: npm packages and the build the server embeds"
  ./scripts/build-web.sh
  step "tests"
  cargo test --workspace --locked
}

stage_docs() {
  step "documentation: warnings and broken intra-doc links denied"
  RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --locked --quiet
  step "rust-version: every crate declares the workspace's"
  local declared
  declared=$(awk -F'"' '/^rust-version = / { print $2; exit }' Cargo.toml)
  cargo metadata --format-version 1 --no-deps --locked | python3 -c '
import json, sys
declared = sys.argv[1]
off = [p["name"] + " (" + str(p["rust_version"]) + ")"
       for p in json.load(sys.stdin)["packages"] if p["rust_version"] != declared]
if off:
    sys.exit("crates off the declared rust-version " + declared + ": " + ", ".join(off))
print("every crate declares rust-version", declared)
' "$declared"
}

stage_fuzz() {
  step "fuzzing (cargo-fuzz): every input decoder for ${DATCOS_FUZZ_SECONDS:-20} s; DATCOS_FUZZ_SECONDS=N for longer"
  ./scripts/fuzz.sh
}

stage_python() {
  scripts/setup.sh venv
  cargo build --locked -p datcos-agent -p datcos-server
  step "third-party clients: eclipse-zenoh for Python reads the agent"
  "$venv/bin/python" tests/python/agent_payloads.py "$CARGO_TARGET_DIR/debug/datcos-agent"
  step "the README's Python client, as written, against a demo"
  "$venv/bin/python" tests/python/readme_client.py "$CARGO_TARGET_DIR/debug/datcos-server"
  step "third-party clients: the Python mcap library reads a recording of the demo"
  "$venv/bin/python" tests/python/mcap_channels.py
  step "third-party clients: python-can reads the VESC and ODrive fixtures, decoded by its own layouts"
  "$venv/bin/python" tests/python/controller_frames.py
  step "schemathesis against the OpenAPI document of a running server: no 500, no panic"
  tests/api/schemathesis.sh "$CARGO_TARGET_DIR/debug/datcos-server" "$venv/bin/schemathesis"
}

stage_faults() {
  scripts/setup.sh venv zenohd openssl
  cargo build --locked -p datcos-agent -p datcos-server
  step "multi-host faults: namespaces (or loopback), TLS and access control, five faults, a venue"
  $sudo "$venv/bin/python" tests/faults/harness.py --bin "$CARGO_TARGET_DIR/debug" \
    --zenohd "$CARGO_TARGET_DIR/tools/bin/zenohd"
}

stage_browser() {
  scripts/setup.sh chromium
  ./scripts/build-web.sh
  cargo build --locked -p datcos-server
  step "browser tests: the dashboard in Debian's headless Chromium against a demo"
  (cd web && CHROMIUM="$(command -v chromium)" npm test --silent)
}

stages=("$@")
[ ${#stages[@]} -gt 0 ] || stages=("${all[@]}")
for stage in "${stages[@]}"; do
  case " ${all[*]} " in
    *" $stage "*) ;;
    *) echo "unknown stage '$stage': ${all[*]}" >&2; exit 2 ;;
  esac
done
for stage in "${stages[@]}"; do
  "stage_$stage"
done

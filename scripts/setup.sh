#!/usr/bin/env bash
# The host pieces the test stages need, each installed once and only when
# missing:
#
#   scripts/setup.sh chromium openssl zenohd venv thumbv7em
#
# chromium and openssl come from Debian; zenohd is the stock router of the
# version Cargo.lock pins, built into $CARGO_TARGET_DIR/tools/bin; venv is
# the Python virtualenv of tests/python/requirements.txt in
# $CARGO_TARGET_DIR/python-venv; thumbv7em is the Cortex-M4F core library
# (rustup target thumbv7em-none-eabihf) the node code is built for.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/target-dir.sh

sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo"

debian() {
  command -v "$1" >/dev/null && return
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "$1" >/dev/null
}

zenohd() {
  local version tools="$CARGO_TARGET_DIR/tools"
  version=$(awk '/^name = "zenoh"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)
  if ! "$tools/bin/zenohd" --version 2>/dev/null | grep -q "zenohd v$version "; then
    echo "installing the stock zenohd $version (the version the project pins)"
    CARGO_TARGET_DIR="$tools/build" cargo install --locked --quiet --root "$tools" "zenohd@$version"
    rm -rf "$tools/build"
  fi
}

venv() {
  local venv="$CARGO_TARGET_DIR/python-venv"
  [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --disable-pip-version-check -r tests/python/requirements.txt
}

thumbv7em() {
  rustup target list --installed 2>/dev/null | grep -qx thumbv7em-none-eabihf && return
  # Without rustup's server in reach the stage says so and builds for the host only.
  rustup target add thumbv7em-none-eabihf >/dev/null 2>&1 ||
    echo "setup.sh: rustup could not add thumbv7em-none-eabihf" >&2
}

[ $# -gt 0 ] || { echo "usage: scripts/setup.sh chromium|openssl|zenohd|venv|thumbv7em ..." >&2; exit 2; }
for piece in "$@"; do
  case $piece in
    chromium | openssl) debian "$piece" ;;
    zenohd) zenohd ;;
    venv) venv ;;
    thumbv7em) thumbv7em ;;
    *) echo "setup.sh: unknown piece '$piece': chromium openssl zenohd venv thumbv7em" >&2; exit 2 ;;
  esac
done

#!/usr/bin/env bash
# The host pieces the test stages need, each installed once and only when
# missing:
#
#   scripts/setup.sh chromium openssl zenohd venv
#
# chromium and openssl come from Debian; zenohd is the stock router of the
# version Cargo.lock pins, built into $CARGO_TARGET_DIR/tools/bin; venv is
# the Python virtualenv of tests/python/requirements.txt in
# $CARGO_TARGET_DIR/python-venv.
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

[ $# -gt 0 ] || { echo "usage: scripts/setup.sh chromium|openssl|zenohd|venv ..." >&2; exit 2; }
for piece in "$@"; do
  case $piece in
    chromium | openssl) debian "$piece" ;;
    zenohd) zenohd ;;
    venv) venv ;;
    *) echo "setup.sh: unknown piece '$piece': chromium openssl zenohd venv" >&2; exit 2 ;;
  esac
done

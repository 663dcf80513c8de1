#!/usr/bin/env bash
# Checks the units: `systemd-analyze verify` finds no error, and
# `systemd-analyze security` rates each service's exposure at most 2.5 of
# 10 ("OK"). The binaries are stood in for by /bin/true, as they are not
# installed where the test command runs.
set -euo pipefail
cd "$(dirname "$0")"
if ! command -v systemd-analyze >/dev/null; then
  echo "systemd-analyze is not on this machine: the units are not checked"; exit 0
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp ./*.service "$work/"
sed -i -E 's#/usr/local/bin/(zenohd|datcos-server|datcos-agent)#/bin/true#' "$work"/*.service
SYSTEMD_LOG_LEVEL=warning systemd-analyze verify --man=no "$work"/datcos-{zenohd,server,agent}.service
for unit in datcos-zenohd datcos-server datcos-agent; do
  systemd-analyze security --offline=yes --threshold=25 --no-pager "$work/$unit.service" | tail -1
done

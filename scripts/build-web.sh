#!/usr/bin/env bash
# Builds the dashboard (web/dist, which datcos-server embeds): npm packages
# from the lock file when they are missing or stale, then the Vite build.
set -euo pipefail
cd "$(dirname "$0")/../web"
stamp=node_modules/.package-lock.json
if [ ! -f "$stamp" ] || [ package-lock.json -nt "$stamp" ]; then
  npm ci --no-audit --no-fund
fi
npm run build --silent

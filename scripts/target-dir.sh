# Sourced by the scripts: a persistent target directory keeps repeated runs
# quick; ./target where the cache cannot be written.
if [ -z "${CARGO_TARGET_DIR:-}" ]; then
  CARGO_TARGET_DIR=/var/cache/datcos-target
  mkdir -p "$CARGO_TARGET_DIR" 2>/dev/null && [ -w "$CARGO_TARGET_DIR" ] || CARGO_TARGET_DIR="$PWD/target"
fi
export CARGO_TARGET_DIR

# Sourced by the scripts: a persistent target directory keeps repeated runs
# quick; ./target where the cache cannot be written.
if [ -z "${CARGO_TARGET_DIR:-}" ]; then
  CARGO_TARGET_DIR=/var/cache/datcos-target
  mkdir -p "$CARGO_TARGET_DIR" 2>/dev/null && [ -w "$CARGO_TARGET_DIR" ] || CARGO_TARGET_DIR="$PWD/target"
fi
export CARGO_TARGET_DIR

# Cargo judges a workspace crate fresh by its files' times, not their place:
# what another checkout built would keep that checkout's paths (a test's
# `env!("CARGO_MANIFEST_DIR")`). The first run from a checkout new to this
# target directory marks its files changed, so its crates are built afresh.
datcos_checkout=$(git rev-parse --show-toplevel 2>/dev/null || pwd)
if [ "$(cat "$CARGO_TARGET_DIR/.checkout" 2>/dev/null)" != "$datcos_checkout" ]; then
  (cd "$datcos_checkout" && git ls-files -z 2>/dev/null | xargs -0 -r touch -c) || true
  printf '%s\n' "$datcos_checkout" 2>/dev/null > "$CARGO_TARGET_DIR/.checkout" || true
fi
unset datcos_checkout

#!/usr/bin/env bash
# Runs a scenario with only its first N robots (in file order) through `fleet up`.
#
#   scripts/run-config.sh CONFIG N [fleet up options...]
#
# e.g. scripts/run-config.sh configs/warehouse-64.toml 16 --speed 20 --summary -
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
[ $# -ge 2 ] || { echo "usage: $0 CONFIG N [fleet up options...]" >&2; exit 2; }
config="$1"; n="$2"; shift 2
bin="${FLEET_BIN:-${CARGO_TARGET_DIR:-$here/target}/release}"
case "$n" in ''|*[!0-9]*) echo "N must be a whole number, not '$n'" >&2; exit 2 ;; esac
[ "$n" -ge 1 ] || { echo "N must be at least 1: a run needs a robot" >&2; exit 2; }
[ -f "$config" ] || { echo "$config: no such file" >&2; exit 2; }

# The copy sits next to the original, so a relative [map] file still resolves.
dir="$(cd "$(dirname "$config")" && pwd)"
copy="$dir/.run-config-$$-$(basename "$config")"
trap 'rm -f "$copy"' EXIT
# Keep every line except those of [[robots]] tables after the N-th one; a table ends where
# the next one starts.
awk -v n="$n" '
    /^\[\[robots\]\]/ { robot++; skipping = (robot > n); if (skipping) next }
    /^\[/ && !/^\[\[robots\]\]/ { skipping = 0 }
    !skipping { print }
' "$config" > "$copy"
# (grep -c exits 1 when it counts nothing, which set -e would take for a failure.)
have=$(grep -c '^\[\[robots\]\]' "$copy" || true)
[ "$have" -eq "$n" ] || { echo "$config has only $have robots" >&2; exit 2; }
"$bin/fleet" up "$copy" "$@"

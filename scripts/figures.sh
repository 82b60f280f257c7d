#!/usr/bin/env bash
# Regenerates the README's figures: plans maze1, maze2 and blocked and draws each one's map
# figure and space-time figure into docs/figures/ (small SVG files, committed). The figures
# are deterministic: running this again on an unchanged planner changes no byte.
#
#   scripts/figures.sh            # from anywhere inside the repo
set -euo pipefail
cd "$(dirname "$0")/.."

cargo build --release --quiet --bin fleet
fleet="${CARGO_TARGET_DIR:-target}/release/fleet"
out=docs/figures
mkdir -p "$out"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

for name in maze1 maze2 blocked; do
  # Exit 3 means some robot has no path: that is the point of "blocked".
  "$fleet" plan "configs/$name.toml" --out "$work/$name.json" || [ $? -eq 3 ]
  "$fleet" render "$work/$name.json" --out "$out/$name-map.svg"
  "$fleet" render "$work/$name.json" --space-time --out "$out/$name-space-time.svg"
done
ls -l "$out"

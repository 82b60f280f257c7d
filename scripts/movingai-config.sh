#!/usr/bin/env bash
# Writes a fleet config (TOML) with the first N agents of a MovingAI scenario, in scen order,
# so that `fleet up` on it and `fleet plan --map MAP --scen SCEN --agents N` plan the same
# instance. The map is named by its absolute path.
#
#   scripts/movingai-config.sh MAP SCEN N > config.toml
#
# bench-runtime.sh runs its instances through it; bench-detection.sh and chaos.sh take its
# output as their CONFIG.
set -euo pipefail

if [ $# -ne 3 ]; then
    echo "usage: movingai-config.sh MAP SCEN N" >&2
    exit 2
fi
map="$1" scen="$2" n="$3"
case "$n" in ''|*[!0-9]*) echo "movingai-config: N must be a whole number, not '$n'" >&2; exit 2 ;; esac
for f in "$map" "$scen"; do
    [ -f "$f" ] || { echo "movingai-config: $f: no such file" >&2; exit 2; }
done
agents=$(($(wc -l < "$scen") - 1))
if [ "$n" -gt "$agents" ]; then
    echo "movingai-config: $scen has $agents agents, not $n" >&2
    exit 2
fi
map="$(cd "$(dirname "$map")" && pwd)/$(basename "$map")"
echo "name = \"$(basename "$scen" .scen)-$n\""
echo "[map]"
echo "file = \"$map\""
# sed, not tail | head: with pipefail, head closing the pipe early (SIGPIPE in tail) would end
# the script without a word.
sed -n "2,$((n + 1))p" "$scen" |
    awk -F'\t' '{ printf "[[robots]]\nstart = [%d, %d]\ngoal = [%d, %d]\n", $5, $6, $7, $8 }'

#!/usr/bin/env bash
# Benchmarks the decentralized runtime against in-process planning on MovingAI instances:
# for each robot count N, a scenario with the first N agents of MAP/SCEN is run by
# `fleet up --timings` (all robot processes start first; the simulator opens their planning
# gate) and planned by `fleet plan`. Prints one JSON line per N: the pipeline's time from all
# connected to the last path, in-process planning time, RSS per robot process, the summary.
#
#   scripts/bench-runtime.sh [N...]      (default: 32 128 256)
#
# MAP and SCEN default to warehouse-10-20-10-2-1 random-1 in ../shared/benchmarks.
# It measures the binaries a deployment ships, from scripts/build-deploy.sh (the release
# build with link-time optimisation, linked statically), or FLEET_BIN=DIR.
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
host="$(rustc -vV | sed -n 's/^host: //p')"
bin="${FLEET_BIN:-${CARGO_TARGET_DIR:-$here/target}/$host/ship}"
for b in fleet fleet-robot fleet-sim; do
    if [ ! -x "$bin/$b" ]; then
        echo "bench-runtime: no $bin/$b; build it with: scripts/build-deploy.sh" >&2
        exit 2
    fi
done
map="${MAP:-$here/../shared/benchmarks/maps/warehouse-10-20-10-2-1.map}"
scen="${SCEN:-$here/../shared/benchmarks/scen/warehouse-10-20-10-2-1-random-1.scen}"
speed="${SPEED:-10}"
map="$(cd "$(dirname "$map")" && pwd)/$(basename "$map")"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
ulimit -n "$(ulimit -Hn)" 2>/dev/null || true

for n in "${@:-32 128 256}"; do
    config="$work/bench-$n.toml"
    {
        echo "name = \"bench-$n\""
        echo "[map]"
        echo "file = \"$map\""
        # sed, not tail | head: with pipefail, head closing the pipe early (SIGPIPE in tail)
        # would end the script without a word.
        sed -n "2,$((n + 1))p" "$scen" | awk -F'\t' '{ printf "[[robots]]\nstart = [%d, %d]\ngoal = [%d, %d]\n", $5, $6, $7, $8 }'
    } > "$config"
    plan_ms=$("$bin/fleet" plan --map "$map" --scen "$scen" --agents "$n" --out "$work/plan.json" >/dev/null; \
        sed -n 's/.*"planning_ms": *\([0-9.]*\).*/\1/p' "$work/plan.json" | head -1)
    set +e
    "$bin/fleet" up "$config" --speed "$speed" --timings "$work/t.json" --summary "$work/s.json" 2>"$work/err"
    code=$?
    set -e
    echo "{\"robots\": $n, \"exit\": $code, \"in_process_plan_ms\": $plan_ms, \"timings\": $(tr -d '\n ' < "$work/t.json"), \"summary\": $(tr -d '\n ' < "$work/s.json")}"
done

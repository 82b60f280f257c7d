#!/usr/bin/env bash
# Benchmarks the decentralized runtime against in-process planning on a MovingAI instance:
# for each robot count N, a scenario with the first N agents of MAP/SCEN is run by
# `fleet up --timings` and planned by `fleet plan`. Prints one JSON line per N with what the
# scaling table of the README reports:
#
#   spawn -> all connected, the pipeline (all connected -> the plan is final) against in-process
#   planning, RSS/PSS and fds per robot process, the simulator's fds, the run's files in
#   /dev/shm, how far MemAvailable fell, spawn -> every robot done, and the summary
#   (arrived, collisions).
#
#   scripts/bench-runtime.sh [N...]      (default: 32 128 256)
#   MAP=... SCEN=... scripts/bench-runtime.sh 1000
#
# MAP and SCEN default to warehouse-10-20-10-2-1 random-1 in ../shared/benchmarks; SPEED
# (sim seconds per wall second, default 10) and TIMEOUT (wall seconds, default 1800) can be
# set. It measures the binaries a deployment ships, from scripts/build-deploy.sh (the release
# build with link-time optimisation, linked statically), or FLEET_BIN=DIR. Run it on a quiet
# machine: every robot is a process, and two cores are all there is.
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
timeout="${TIMEOUT:-1800}"
for f in "$map" "$scen"; do
    if [ ! -f "$f" ]; then
        echo "bench-runtime: $f: no such file" >&2
        exit 2
    fi
done
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
ulimit -n "$(ulimit -Hn)" 2>/dev/null || true

for n in "${@:-32 128 256}"; do
    config="$work/bench-$n.toml"
    "$here/scripts/movingai-config.sh" "$map" "$scen" "$n" > "$config"
    "$bin/fleet" plan --map "$map" --scen "$scen" --agents "$n" --out "$work/plan.json" >/dev/null 2>&1 || true
    plan_ms=$(sed -n 's/.*"planning_ms": *\([0-9.]*\).*/\1/p' "$work/plan.json" | head -1)
    set +e
    FLEET_RUN_DIR="$work/runs" "$bin/fleet" up "$config" --speed "$speed" --timeout "$timeout" \
        --timings "$work/t.json" --summary "$work/s.json" 2>"$work/err"
    code=$?
    set -e
    if [ ! -s "$work/t.json" ] || [ ! -s "$work/s.json" ]; then
        echo "bench-runtime: $n robots: fleet up exited $code without its outputs:" >&2
        tail -5 "$work/err" >&2
        continue
    fi
    python3 - "$n" "$(basename "$map")" "$code" "${plan_ms:-null}" "$work/t.json" "$work/s.json" <<'PY'
import json, sys
n, map_name, code, plan_ms, timings, summary = sys.argv[1:]
s = json.load(open(summary))
s.pop("details", None)
print(json.dumps({"robots": int(n), "map": map_name, "exit": int(code),
                  "in_process_plan_ms": None if plan_ms == "null" else float(plan_ms),
                  "timings": json.load(open(timings)), "summary": s}))
PY
done

#!/usr/bin/env bash
# Chaos runs: many `fleet up` runs, each hit by random faults while its robots move: robot
# processes SIGKILLed (one or two at once) and SIGSTOPped for a random while, then SIGCONTed.
# Prints one line per run (faults, exit code, arrivals, collisions, restarts, lost robots)
# and a total. fleet up restarts what dies, so every robot should arrive, with 0 collisions.
#
#   scripts/chaos.sh [RUNS] [CONFIG] [SPEED] [SEED]
#
# e.g. scripts/chaos.sh 100 configs/random-32-32-10-32.toml 10 1
set -uo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
runs="${1:-10}"
config="${2:-$here/configs/random-32-32-10-32.toml}"
speed="${3:-10}"
RANDOM="${4:-1}"
bin="${FLEET_BIN:-${CARGO_TARGET_DIR:-$here/target}/release}"
case "$runs" in ''|*[!0-9]*) echo "RUNS must be a whole number, not '$runs'" >&2; exit 2 ;; esac
[ -x "$bin/fleet" ] || { echo "build first: cargo build --release (no $bin/fleet)" >&2; exit 2; }
robots=$(grep -c '^\[\[robots\]\]' "$config")
[ "$robots" -gt 0 ] || { echo "$config has no robots" >&2; exit 2; }

work="$(mktemp -d)"
export FLEET_RUN_DIR="$work/runs"
current=""
cleanup() {
    [ -n "$current" ] && pkill -KILL -f -- "--run $current( |$)" 2>/dev/null
    rm -rf "$work"
}
trap cleanup EXIT

# The pid of robot $2 of run $1 (empty if it is not running right now).
robot_pid() { pgrep -f -- "fleet-robot --run $1 .*--id $2( |$)" | head -n1; }

total_collisions=0; total_faults=0; all_arrived=0; total_restarts=0
printf '%-4s %-6s %-4s %-8s %-10s %-8s %-8s %s\n' run faults exit reached collisions restarts lost wall_s
for i in $(seq 1 "$runs"); do
    name="chaos-$$-$i"
    current="$name"
    summary="$work/summary-$i.json"
    events="$work/events-$i"
    "$bin/fleet" up "$config" --speed "$speed" --run "$name" --summary "$summary" \
        --events "$events" >/dev/null 2>"$work/log-$i" &
    up=$!
    faults=0
    # Wait (up to a minute: a large fleet connects and plans first) until the robots move,
    # then inject 1 to 3 faults a random while apart.
    for _ in $(seq 1 1200); do
        grep -q '"event":"moving"' "$events" 2>/dev/null && break
        kill -0 "$up" 2>/dev/null || break
        sleep 0.05
    done
    for _ in $(seq 1 $((1 + RANDOM % 3))); do
        sleep "0.$((RANDOM % 9 + 1))"
        kill -0 "$up" 2>/dev/null || break
        victim=$((1 + RANDOM % robots))
        pid="$(robot_pid "$name" "$victim")"
        [ -n "$pid" ] || continue
        case $((RANDOM % 3)) in
            0) kill -KILL "$pid" ;;
            1) other="$(robot_pid "$name" $((1 + (victim % robots))))"
               kill -KILL "$pid" ${other:+"$other"} ;;
            2) kill -STOP "$pid"; sleep "$((RANDOM % 3)).$((RANDOM % 10))"; kill -CONT "$pid" ;;
        esac
        faults=$((faults + 1))
    done
    wait "$up"; code=$?
    current=""
    line=$(python3 - "$summary" <<'EOF'
import json, sys
try:
    s = json.load(open(sys.argv[1]))
except Exception:
    print("- - - - -"); sys.exit()
print(f"{s['reached']}/{s['robots']} {s['collisions']} {s['restarts']} "
      f"{','.join(map(str, s['lost'])) or '-'} {s['wall_s']}")
EOF
)
    read -r reached collisions restarts lost wall <<<"$line"
    printf '%-4s %-6s %-4s %-8s %-10s %-8s %-8s %s\n' "$i" "$faults" "$code" "$reached" \
        "$collisions" "$restarts" "$lost" "$wall"
    total_faults=$((total_faults + faults))
    [ "$collisions" != "-" ] && total_collisions=$((total_collisions + collisions))
    [ "$restarts" != "-" ] && total_restarts=$((total_restarts + restarts))
    [ "$reached" = "$robots/$robots" ] && all_arrived=$((all_arrived + 1))
done
echo "runs $runs  faults $total_faults  restarts $total_restarts  collisions $total_collisions  runs with every robot arrived $all_arrived/$runs"
[ "$total_collisions" -eq 0 ] && [ "$all_arrived" -eq "$runs" ]

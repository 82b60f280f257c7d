#!/usr/bin/env bash
# How fast a killed robot is noticed: SIGKILLs one moving robot per run and reads the log
# timestamps of the simulator declaring it lost and of every other robot starting to halt.
#
#   scripts/bench-detection.sh [RUNS] [CONFIG] [SPEED] [fleet up options...]
#
# Prints per run: kill -> declared lost, kill -> last robot halting (wall milliseconds).
set -uo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
runs="${1:-5}"
config="${2:-$here/configs/random-32-32-10-32.toml}"
speed="${3:-10}"
shift $(( $# < 3 ? $# : 3 ))
bin="${FLEET_BIN:-${CARGO_TARGET_DIR:-$here/target}/release}"
[ -x "$bin/fleet" ] || { echo "build first: cargo build --release" >&2; exit 2; }
robots=$(grep -c '^\[\[robots\]\]' "$config")
work="$(mktemp -d)"
export FLEET_RUN_DIR="$work/runs"
trap 'pkill -KILL -f -- "--run detect-$$-" 2>/dev/null; rm -rf "$work"' EXIT

echo "run  victim  kill->lost_ms  kill->all_halting_ms  halting_robots"
for i in $(seq 1 "$runs"); do
    name="detect-$$-$i"
    log="$work/log-$i"
    RUST_LOG="warn,fleet::runtime::sim=info,fleet::robot=info" \
        "$bin/fleet" up "$config" --speed "$speed" --run "$name" --events "$work/events-$i" \
        "$@" >/dev/null 2>"$log" &
    up=$!
    until grep -q '"event":"moving"' "$work/events-$i" 2>/dev/null; do sleep 0.02; done
    sleep 0.5
    victim=$((1 + (i * 7) % robots))
    pid=$(pgrep -f -- "fleet-robot --run $name .*--id $victim( |$)" | head -n1)
    t_kill=$(date +%s.%N)
    kill -KILL "$pid"
    wait "$up"
    python3 - "$log" "$t_kill" "$i" "$victim" <<'EOF'
import re, sys, datetime
log, t_kill, run, victim = sys.argv[1], float(sys.argv[2]), sys.argv[3], sys.argv[4]
def stamp(line):
    t = line.split()[0].rstrip("Z")
    return datetime.datetime.fromisoformat(t).replace(tzinfo=datetime.timezone.utc).timestamp()
lost = halting = None
count = 0
for line in open(log):
    if not line[:4].isdigit():
        continue
    if "robot lost" in line and lost is None:
        lost = stamp(line)
    if "halting to replan" in line and re.search(r"generation=1\b", line):
        halting = stamp(line)
        count += 1
ms = lambda t: "-" if t is None else f"{(t - t_kill) * 1e3:.0f}"
print(f"{run:>3}  {victim:>6}  {ms(lost):>13}  {ms(halting):>20}  {count:>14}")
EOF
done

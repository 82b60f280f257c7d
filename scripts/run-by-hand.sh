#!/usr/bin/env bash
# Starts a fleet run process by process, the way a deployment would (one systemd unit per
# robot, or each robot's own computer): first the simulator, then every robot, each told
# only the run's name, the scenario and its id. No supervisor: the processes find each other
# through the run's iceoryx2 namespace.
#
#   scripts/run-by-hand.sh [CONFIG] [SPEED]
#
# CONFIG defaults to configs/maze1.toml, SPEED (sim seconds per wall second) to 1. Build
# first: cargo build --release --bins (or set FLEET_BIN to the directory of the binaries).
# Exits as `fleet up` does: 0 every robot arrived, 3 some goal unreachable, 1 a collision or
# a failure.
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
config="${1:-$here/configs/maze1.toml}"
speed="${2:-1}"
bin="${FLEET_BIN:-${CARGO_TARGET_DIR:-$here/target}/release}"
run="by-hand-$$"
export FLEET_RUN_DIR="${FLEET_RUN_DIR:-/tmp/fleet-runs}"

robots=$(grep -c '^\[\[robots\]\]' "$config")
pids=()
cleanup() {
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    wait 2>/dev/null || true
    # The run's shared memory starts with its prefix, which is in the generated config.
    prefix=$(sed -n 's/^prefix = "\(.*\)"/\1/p' "$FLEET_RUN_DIR/$run/iceoryx2.toml" 2>/dev/null || true)
    [ -n "$prefix" ] && rm -rf /dev/shm/"$prefix"*
    rm -rf "${FLEET_RUN_DIR:?}/$run"
    rm -f "/tmp/$run.result.json"
}
trap cleanup EXIT

echo "run $run: $config, $robots robots, speed $speed"
"$bin/fleet-sim" --run "$run" --config "$config" --speed "$speed" --trace "/tmp/$run.trace" \
    --result "/tmp/$run.result.json" &
sim=$!
pids+=("$sim")
for id in $(seq 1 "$robots"); do
    "$bin/fleet-robot" --run "$run" --config "$config" --id "$id" &
    pids+=("$!")
done
# The simulator ends the run when every robot has arrived or reported that it cannot.
status=0
wait "$sim" || status=$?
for pid in "${pids[@]:1}"; do wait "$pid" || true; done
pids=()
# The verdict of `fleet up` (DESIGN.md): 3 when a goal was unreachable without a collision.
if [ "$status" -eq 0 ] && ! grep -q '"unreachable": \[\]' "/tmp/$run.result.json"; then
    status=3
fi
echo "simulator exited; exit $status (0 all arrived, 3 some goal unreachable, 1 a collision or a failure); trace in /tmp/$run.trace"
exit "$status"

#!/usr/bin/env python3
"""Where the decentralized planning chain's time goes, from the robots' log.

    RUST_LOG=warn,fleet::chain=debug fleet up CONFIG --timings t.json 2> chain.log
    scripts/planning-chain.py chain.log

Every robot process logs one `fleet::chain` line per pass that took in paths or published
its own (robot, when the pass began on the machine's clock, time to its planning step, paths
taken in, the take-in time, the step's time, whether it published, whether its doorbell
woke it). This prints, for the first epoch: the chain's length (first pass to last path
out), what the robots did inside that window, and each hop split into the wake-up (previous
robot's step done -> this robot's pass begins; it includes the previous robot's sending and
ringing, and is negative when the pass began before), the take-in at the turn and the step.
Hops pair the paths in the order they went out, which is the chain's order.
Standard library only.
"""
import re
import sys

FIELD = re.compile(r"(\w+)=(\S+)")
NUMBERS = ("robot", "began_unix_us", "to_step_us", "paths_taken", "take_in_us", "step_us")


def passes(path):
    with open(path, errors="replace") as log:
        for n, line in enumerate(log, 1):
            if " fleet::chain: pass " not in line:
                continue
            f = dict(FIELD.findall(line))
            try:
                p = {k: int(f[k]) for k in NUMBERS}
            except (KeyError, ValueError):
                print(f"{path}:{n}: skipped: a fleet::chain line without its numbers", file=sys.stderr)
                continue
            p["published"] = f.get("published") == "true"
            yield p


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: planning-chain.py LOG")
    every = list(passes(sys.argv[1]))
    if not every:
        sys.exit(f"{sys.argv[1]}: no fleet::chain lines (run with RUST_LOG=fleet::chain=debug)")
    done = lambda p: p["began_unix_us"] + p["to_step_us"] + p["step_us"]
    first = {}
    for p in every:
        if p["published"]:
            first.setdefault(p["robot"], p)
    if not first:
        sys.exit(f"{sys.argv[1]}: no pass published a path")
    # In the order the paths went out: the chain's order, whatever the robots' priorities.
    robots = sorted(first, key=lambda r: done(first[r]))
    start = min(p["began_unix_us"] for p in every)
    end = max(done(first[r]) for r in robots)
    inside = [p for p in every if p["began_unix_us"] < end]
    print(f"robots published: {len(robots)}; chain: {(end - start) / 1e3:.1f} ms")
    print(
        f"inside it: {len(inside)} passes, {sum(p['paths_taken'] for p in inside)} paths taken in "
        f"({sum(p['take_in_us'] for p in inside) / 1e3:.1f} ms), "
        f"steps {sum(p['step_us'] for p in inside) / 1e3:.1f} ms"
    )
    hops = []
    for before, r in zip(robots, robots[1:]):
        prev, p = first[before], first[r]
        hops.append((done(p) - done(prev), p["began_unix_us"] - done(prev), p["take_in_us"], p["step_us"], p["paths_taken"]))
    if not hops:
        return
    total = lambda i: sum(h[i] for h in hops) / 1e3
    median = lambda i: sorted(h[i] for h in hops)[len(hops) // 2]
    print(
        f"hops: {len(hops)}, {total(0):.1f} ms = wake-up {total(1):.1f} + take-in at the turn "
        f"{total(2):.1f} + step {total(3):.1f} + the rest"
    )
    print(f"median hop {median(0)} us: wake-up {median(1)}, take-in {median(2)}, step {median(3)}")
    missed = sum(1 for h in hops if h[4] > 2)
    print(f"robots that took in more than two paths at their turn: {missed} of {len(hops)}")


if __name__ == "__main__":
    main()

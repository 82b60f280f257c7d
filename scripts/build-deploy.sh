#!/usr/bin/env bash
# Builds the binaries a deployment ships: the `deploy` profile (release with link-time
# optimisation and one codegen unit, Cargo.toml; fleet-robot from `deploy-robot`, the same
# with panics that abort) and, on glibc Linux, linked statically.
# A dynamically linked robot process maps libc, libm, libgcc_s and the loader whole (2 MiB of
# resident pages in every process at 128 robots); linked statically it carries only the parts
# it calls. Static linking needs an explicit --target: without one, cargo would link build
# scripts and proc-macros statically too, and proc-macros cannot be.
#
#   scripts/build-deploy.sh        prints the directory of the binaries on its last line
#                                  (target/<host>/ship)
#
# scripts/bench-runtime.sh measures this build.
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
host="$(rustc -vV | sed -n 's/^host: //p')"
case "$host" in
    *-linux-gnu) export RUSTFLAGS="${RUSTFLAGS:-} -C target-feature=+crt-static" ;;
    *) echo "build-deploy: $host is not glibc Linux; building it linked dynamically" >&2 ;;
esac
cd "$here"
cargo build --profile deploy --bin fleet --bin fleet-sim --target "$host" >&2
# fleet-robot without unwinding (the deploy-robot profile, Cargo.toml).
cargo build --profile deploy-robot --bin fleet-robot --target "$host" >&2
# The shipped set in a folder of its own, since `fleet up` starts the fleet-robot beside it:
# cargo writes its profiles' folders again on every build, this one never. Each file is
# copied under a temporary name and renamed, so a run that starts meanwhile gets a whole one.
out="${CARGO_TARGET_DIR:-$here/target}/$host"
ship="$out/ship"
mkdir -p "$ship"
for b in deploy/fleet deploy/fleet-sim deploy-robot/fleet-robot; do
    name="$(basename "$b")"
    cp "$out/$b" "$ship/.$name.new"
    mv -f "$ship/.$name.new" "$ship/$name"
done
echo "$ship"

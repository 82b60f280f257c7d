#!/usr/bin/env bash
# Builds the binaries a deployment ships: the `deploy` profile (release with link-time
# optimisation and one codegen unit, Cargo.toml) and, on glibc Linux, linked statically.
# A dynamically linked robot process maps libc, libm, libgcc_s and the loader whole (2 MiB of
# resident pages in every process at 128 robots); linked statically it carries only the parts
# it calls. Static linking needs an explicit --target: without one, cargo would link build
# scripts and proc-macros statically too, and proc-macros cannot be.
#
#   scripts/build-deploy.sh        prints the directory of the binaries on its last line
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
cargo build --profile deploy --bins --target "$host" >&2
echo "${CARGO_TARGET_DIR:-$here/target}/$host/deploy"

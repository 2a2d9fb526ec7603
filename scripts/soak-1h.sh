#!/usr/bin/env bash
# The one-hour soak with every fault kind (issue 5): realtime at 100 Hz, every tick
# recorded, faults from a fixed seed. Writes its run folder OUTSIDE the repository.
# Usage: scripts/soak-1h.sh [OUT_DIR] [extra swarm soak arguments...]
# Exit code: that of `swarm soak` (0: every invariant held; see OUT_DIR/soak.json).
set -euo pipefail
cd "$(dirname "$0")/.."
out="${1:-/work/soak-1h}"
shift || true
if [ -e "$out/events.jsonl" ]; then
    echo "soak-1h: $out already holds a run; give another folder or remove it" >&2
    exit 2
fi
cargo build --release --workspace --locked
# Run from a private copy of the binaries: a rebuild during the hour must not change
# (or briefly remove) what a restarted agent or navigator executes.
mkdir -p "$out"
bin="$out/bin"
mkdir -p "$bin"
cp target/release/swarm target/release/swarm-world target/release/swarm-navigator \
    target/release/swarm-agent "$bin/"
exec "$bin/swarm" soak soak-circle \
    --duration 1h --rate 100 --chaos all --seed 2026 --record-every 1 \
    --out "$out" "$@"

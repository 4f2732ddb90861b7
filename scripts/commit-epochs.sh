#!/usr/bin/env bash
# Commits run directories to git each time one of them finishes an epoch, so that a training
# spread over several sessions or machines keeps every finished epoch even if its machine is
# shut down without warning (only committed files outlive such a machine here; `runs/` is
# ignored, so the directories are added with -f). Each commit names only the run directory it
# carries: other staged or unstaged work is never committed by it.
#
# Usage: scripts/commit-epochs.sh RUN_DIR... (e.g. runs/reproduce/eth/e32-clip100/graph-tern/eth/B-seed0)
# Environment: POLL_S (default 60), how often the checkpoints are looked at; SETTLE_S
# (default 20), how long a new checkpoint is left before committing (the epoch's logs finish).
# Stops when killed; run it beside the trainings, e.g. with nohup.
set -uo pipefail
cd "$(git rev-parse --show-toplevel)" || exit 1
[ $# -ge 1 ] || { echo "usage: $0 RUN_DIR..." >&2; exit 2; }
declare -A last
newest_epoch() {
    ls "$1/checkpoint" 2>/dev/null | sed -n 's/^scheduler-\([0-9]*\)\.bpk$/\1/p' | sort -n | tail -n 1
}
for d in "$@"; do last[$d]=$(newest_epoch "$d"); done
while true; do
    for d in "$@"; do
        n=$(newest_epoch "$d")
        [ -n "$n" ] && [ "$n" != "${last[$d]}" ] || continue
        sleep "${SETTLE_S:-20}"
        for _ in 1 2 3 4 5; do
            # Another git command may hold the index lock for a moment: try again.
            if git add -f -- "$d" && git commit -q -m "runs: $d through epoch $n" -- "$d"; then
                last[$d]=$n
                echo "$(date -u +%FT%TZ) committed $d epoch $n"
                break
            fi
            sleep 15
        done
    done
    sleep "${POLL_S:-60}"
done

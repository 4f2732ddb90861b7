#!/usr/bin/env bash
# The GPU figures of issues 10-12 in one run on a GPU machine with no internet, each part
# under its own time limit so that a short loan still yields the first ones:
#   1. Graph-TERN: the train-step bench (B and B+SSWNP, 128 eth windows drawn evenly over the
#      training part) on wgpu (and on the CPU unless SKIP_CPU=1);
#   2. GroupNet on the NBA stand-in and 3. AutoBot on the TrajNet++ stand-in: one epoch of B
#      and B+SSWNP of the CPU learning-run profiles on wgpu; each table's header estimates
#      the original schedule (100 / 150 epochs on all windows) on that device;
#   4. Graph-TERN: an EPOCHS-epoch eth run of B and B+SSWNP on wgpu (its s/epoch column).
#
# Usage: scripts/gpu-bench.sh XTASK DATA_DIR [OUT_DIR]
#   XTASK     an xtask binary built (on a machine with the crates) with
#               cargo build -p xtask --features wgpu
#             it needs no network and no Rust toolchain where it runs
#   DATA_DIR  the data folder holding eth_ucy/, nba/ and trajnetpp/ (e.g. a copy of
#             shared/datasets; scripts/gpu-pack.sh packs binary and data for a device)
#   OUT_DIR   where the logs, tables and run folders go (default: gpu-bench-out)
# Environment: SKIP_CPU=1 skips the CPU bench; EPOCHS (default 2); PART_LIMIT_S (default 240),
# the wall-time limit of each part; PARTS (default "gt-bench nba trajnet eth"); GT_PASSES (default
# "1,8"), the Graph-TERN bench's backward passes per step.
set -euo pipefail
if [ $# -lt 2 ]; then
    sed -n '2,20p' "$0"
    exit 2
fi
xtask=$(realpath "$1")
data=$(realpath "$2")
out=${3:-gpu-bench-out}
epochs=${EPOCHS:-2}
limit=${PART_LIMIT_S:-240}
parts=${PARTS:-gt-bench nba trajnet eth}
# One 128-window pass and training's 8 passes of 16: a GPU may prefer the larger kernels.
gt_passes=${GT_PASSES:-1,8}
mkdir -p "$out"
out=$(realpath "$out")
log() { echo "== $(date -u +%FT%TZ) $*" | tee -a "$out/summary.txt"; }

log "machine: $(nproc) CPU threads, $(free -g | awk '/Mem:/ {print $2}') GiB RAM"
if command -v nvidia-smi >/dev/null; then
    nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv | tee -a "$out/summary.txt"
    # GPU memory in use, every 0.5 s, for the peak (the bench's peak MiB is host memory).
    nvidia-smi --query-gpu=timestamp,memory.used --format=csv -lms 500 >"$out/gpu-memory.csv" &
    smi=$!
    trap 'kill $smi 2>/dev/null || true' EXIT
fi

# Runs "$@" for at most $limit s; a part that runs out keeps what it wrote (runs resume).
part() {
    local name=$1
    shift
    log "$name (limit ${limit} s)"
    local start=$(date +%s) rc=0
    timeout --signal=INT --kill-after=20 "$limit" "$@" >"$out/$name.txt" 2>&1 || rc=$?
    tail -n 40 "$out/$name.txt"
    log "$name: exit $rc after $(( $(date +%s) - start )) s"
}

for p in $parts; do
    case $p in
    gt-bench)
        part bench-wgpu /usr/bin/time -v "$xtask" bench --only graph-tern --device wgpu \
            --graph-tern-steps 1 --graph-tern-passes "$gt_passes" --data-dir "$data"
        if [ "${SKIP_CPU:-0}" != 1 ]; then
            part bench-flex "$xtask" bench --only graph-tern --device flex \
                --graph-tern-steps 1 --graph-tern-passes "$gt_passes" --data-dir "$data"
        fi
        ;;
    nba)
        part nba-wgpu "$xtask" reproduce nba --models groupnet --max-windows 768,128,256 \
            --epochs 1 --seeds 1 --variants B,B+SSWNP --device wgpu --data-dir "$data" \
            --out-dir "$out/results" --runs-dir "$out/runs"
        ;;
    trajnet)
        part trajnet-wgpu "$xtask" reproduce trajnet --models autobot --max-windows 256,64,128 \
            --epochs 1 --seeds 1 --variants B,B+SSWNP --device wgpu --data-dir "$data" \
            --out-dir "$out/results" --runs-dir "$out/runs"
        ;;
    eth)
        part eth-wgpu "$xtask" reproduce eth --models graph-tern --splits eth --epochs "$epochs" \
            --device wgpu --data-dir "$data" --out-dir "$out/results" --runs-dir "$out/runs"
        ;;
    *) log "unknown part $p (gt-bench, nba, trajnet, eth)" ;;
    esac
done
if [ -f "$out/gpu-memory.csv" ]; then
    log "peak GPU memory: $(awk -F', ' 'NR>1 {gsub(/ MiB/,"",$2); if ($2>m) m=$2} END {print m " MiB"}' "$out/gpu-memory.csv")"
fi
log "done; tables under $out/results, logs in $out"

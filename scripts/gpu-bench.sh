#!/usr/bin/env bash
# Graph-TERN on a GPU machine with no internet: the train-step bench (B and B+SSWNP, 128 eth
# windows drawn evenly over the training part) on wgpu and on the CPU, and a 2-epoch eth run
# of B and B+SSWNP on wgpu, with the wall time of each.
#
# Usage: scripts/gpu-bench.sh XTASK DATA_DIR [OUT_DIR]
#   XTASK     an xtask binary built (on a machine with the crates) with
#               cargo build --release -p xtask --features wgpu
#             it needs no network and no Rust toolchain where it runs
#   DATA_DIR  the data folder holding eth_ucy/ (e.g. a copy of shared/datasets)
#   OUT_DIR   where the logs, tables and run folders go (default: gpu-bench-out)
# Environment: SKIP_CPU=1 skips the CPU bench; EPOCHS (default 2).
set -euo pipefail
if [ $# -lt 2 ]; then
    sed -n '2,14p' "$0"
    exit 2
fi
xtask=$(realpath "$1")
data=$(realpath "$2")
out=${3:-gpu-bench-out}
epochs=${EPOCHS:-2}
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

log "bench, wgpu"
/usr/bin/time -v "$xtask" bench --only graph-tern --device wgpu --data-dir "$data" \
    2> >(tee "$out/bench-wgpu.time" >&2) | tee "$out/bench-wgpu.txt"
if [ "${SKIP_CPU:-0}" != 1 ]; then
    log "bench, flex (CPU)"
    "$xtask" bench --only graph-tern --device flex --data-dir "$data" | tee "$out/bench-flex.txt"
fi

log "eth, $epochs epochs of B and B+SSWNP on wgpu"
start=$(date +%s)
"$xtask" reproduce eth --models graph-tern --splits eth --epochs "$epochs" --device wgpu \
    --data-dir "$data" --out-dir "$out/results" --runs-dir "$out/runs" 2>&1 | tee "$out/eth-train.txt"
log "eth run took $(( $(date +%s) - start )) s"
if [ -f "$out/gpu-memory.csv" ]; then
    log "peak GPU memory: $(awk -F', ' 'NR>1 {gsub(/ MiB/,"",$2); if ($2>m) m=$2} END {print m " MiB"}' "$out/gpu-memory.csv")"
fi
log "done; tables under $out/results, logs in $out"

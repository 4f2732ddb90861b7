#!/usr/bin/env bash
# Packs what scripts/gpu-bench.sh needs on a GPU machine with no internet into one small
# bundle: a stripped xtask built with `--features wgpu` and the data it reads (ETH-UCY, the NBA
# and TrajNet++ stand-ins), xz-compressed so that binary and data travel in a few tens of MB.
#
# Usage: scripts/gpu-pack.sh XTASK DATA_DIR [BUNDLE]   (default BUNDLE: target-gpu/bundle.tar.xz)
# On the device: mkdir -p /tmp/g && tar -xf BUNDLE -C /tmp/g \
#                && scripts/gpu-bench.sh /tmp/g/xtask /tmp/g/data OUT
set -euo pipefail
if [ $# -lt 2 ]; then
    sed -n '2,8p' "$0"
    exit 2
fi
xtask=$(realpath "$1")
data=$(realpath "$2")
bundle=${3:-target-gpu/bundle.tar.xz}
mkdir -p "$(dirname "$bundle")"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/data"
strip -o "$tmp/xtask" "$xtask"
for d in eth_ucy nba trajnetpp; do
    mkdir -p "$tmp/data/$(dirname "$d")"
    cp -r "$data/$d" "$tmp/data/$d"
done
tar -C "$tmp" -cJf "$bundle" xtask data
ls -l "$bundle"

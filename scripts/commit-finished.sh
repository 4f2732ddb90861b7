#!/usr/bin/env bash
# Commits the finished runs under a runs folder: per run what its table cites (config, summary,
# report, curves.csv and its plot, evaluations and the selected weights, best.bpk; each rule's
# own copy, best-valid-*.bpk, stays behind: its test numbers are in summary.json)
# and neither its per-batch logs (train/, valid/: curves.csv holds their epoch values, and
# every command reads it in their place) nor its epoch checkpoints, which are removed from the
# tree once the run has finished
# (an unfinished run keeps them: `--unfinished` commits those runs whole, so that they resume
# from their last epoch on another machine). Each commit names only the run directory it carries.
#
# Usage: scripts/commit-finished.sh [--unfinished] DIR (e.g. runs/reproduce/eth-study)
set -uo pipefail
cd "$(git rev-parse --show-toplevel)" || exit 1
unfinished=0
[ "${1:-}" = "--unfinished" ] && { unfinished=1; shift; }
[ $# -eq 1 ] || { echo "usage: $0 [--unfinished] DIR" >&2; exit 2; }
find "$1" -name config.ron -printf '%h\n' | sort | while read -r d; do
    if [ -f "$d/summary.json" ]; then
        skip=("$d/checkpoint" "$d"/best-valid-*.bpk)
        [ -f "$d/curves.csv" ] && skip+=("$d/train" "$d/valid")
        for s in "${skip[@]}"; do
            git rm -r -q --cached --ignore-unmatch -- "$s" >/dev/null
        done
        find "$d" \( -path "$d/checkpoint" -o \( -path "$d/train" -o -path "$d/valid" \) -a -newer /dev/null -a -exec test -f "$d/curves.csv" \; \) -prune \
            -o -type f ! -name train.lock ! -name '*.partial' ! -name 'best-valid-*.bpk' -print0 | xargs -0 git add -f --
    elif [ $unfinished = 1 ]; then
        find "$d" -type f ! -name train.lock ! -name '*.partial' -print0 | xargs -0 git add -f --
    else
        continue
    fi
    if git diff --cached --name-only | grep -qv "^$d/"; then
        echo "other changes are staged: $d left uncommitted (commit or unstage them first)" >&2
        continue
    fi
    if ! git diff --cached --quiet -- "$d"; then
        # No pathspec: `git commit -- DIR` would take DIR's files from the working tree and
        # undo the removals staged above.
        git commit -q -m "runs: $d ($([ -f "$d/summary.json" ] && echo finished || echo 'in progress, through epoch '"$(ls "$d/checkpoint" 2>/dev/null | sed -n 's/^scheduler-\([0-9]*\)\.bpk$/\1/p' | sort -n | tail -n 1)"))" &&
            echo "committed $d"
    fi
done

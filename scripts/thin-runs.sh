#!/usr/bin/env bash
# Keep a study's runs directory small enough to commit: only summary.json, config.toml and a
# thinned metrics.jsonl per run (docs/study-minigrid.md says what each table reads).
#
#   scripts/thin-runs.sh DIR [EVERY]
#
# Removes checkpoints, logs, the CSV copy of the metrics and TensorBoard event files (the same
# numbers again), then keeps every EVERY-th line of each metrics.jsonl (updates 0, EVERY,
# 2 EVERY, ... and always the last line, which the tables read; 8 by default, 1 keeps them all).
# The curves read at most 100 points, and a 1M-step run logs ~1,000 updates. Idempotent: a study
# continued later thins only what is new (a thinned file's updates are already multiples).
set -euo pipefail
dir="${1:?usage: scripts/thin-runs.sh DIR [EVERY]}"
every="${2:-8}"
[[ -d "$dir" ]] || { echo "thin-runs: $dir is not a directory" >&2; exit 2; }
find "$dir" -type d -name checkpoints -prune -exec rm -rf {} +
find "$dir" \( -name metrics.csv -o -name 'events.out.tfevents.*' -o -name '*.log' \) -delete
find "$dir" -type d -empty -delete
find "$dir" -name metrics.jsonl -print0 | while IFS= read -r -d '' f; do
    awk -v every="$every" '{ line[NR] = $0 } END {
        for (i = 1; i <= NR; i++) {
            u = -1
            if (match(line[i], /"update":[0-9]+/)) u = substr(line[i], RSTART + 9, RLENGTH - 9) + 0
            if (u % every == 0 || i == NR) print line[i]
        } }' "$f" > "$f.thin" && mv "$f.thin" "$f"
done

#!/usr/bin/env bash
# Keep a study's runs directory small enough to commit: only summary.json, config.toml and a
# thinned metrics.jsonl per run (docs/study-minigrid.md says what each table reads).
#
#   scripts/thin-runs.sh DIR [EVERY]
#
# Removes checkpoints, logs, the CSV copy of the metrics and TensorBoard event files (the same
# numbers again), then keeps every EVERY-th line of each metrics.jsonl (updates 0, EVERY,
# 2 EVERY, ... and always the last line, which the tables read; 8 by default, 1 keeps them all),
# in every finished run (one with a summary.json). Only the last line keeps its `time` split.
# The curves read at most 100 points, and a 1M-step run logs ~1,000 updates. Idempotent: a study
# continued later thins only what is new (a thinned file's updates are already multiples).
set -euo pipefail
dir="${1:?usage: scripts/thin-runs.sh DIR [EVERY]}"
every="${2:-8}"
[[ -d "$dir" ]] || { echo "thin-runs: $dir is not a directory" >&2; exit 2; }
# Only finished runs (a summary.json) are thinned: a run still going keeps its checkpoints and
# its open metrics file (rewriting that file under a running writer would lose its later lines),
# so a sweep may go on in the same directory meanwhile.
find "$dir" -name summary.json -print0 | while IFS= read -r -d '' s; do
    run="$(dirname "$s")"
    rm -rf "$run/checkpoints"
    rm -f "$run/metrics.csv" "$run"/events.out.tfevents.* "$run"/*.log
    f="$run/metrics.jsonl"
    [[ -f "$f" ]] || continue
    awk -v every="$every" '{ line[NR] = $0 } END {
        for (i = 1; i <= NR; i++) {
            u = -1
            if (match(line[i], /"update":[0-9]+/)) u = substr(line[i], RSTART + 9, RLENGTH - 9) + 0
            if (u % every == 0 || i == NR) {
                # The per-update time split (a quarter of each line) stays on the last line only:
                # no table or curve reads it, and the summary keeps wall time and sps.
                if (i < NR) sub(/,"time":\{[^}]*\}/, "", line[i])
                print line[i]
            }
        } }' "$f" > "$f.thin" && mv "$f.thin" "$f"
done
# The sweep's per-run logs (`logs/`) go too, a running one's included: its writer keeps the file
# open, and logs are never committed.
find "$dir" -path '*/logs/*' -name '*.log' -delete
find "$dir" -type d -empty -delete

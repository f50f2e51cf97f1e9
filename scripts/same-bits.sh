#!/usr/bin/env bash
# Do two hire binaries train the same bits? Runs each on the same seeded runs, with 1 and 2
# worker threads, and compares every metrics record (wall-clock fields left out) and every
# checkpoint file byte for byte. For refactors that must not change what a run computes.
#
#   scripts/same-bits.sh OLD_HIRE NEW_HIRE [STEPS]
#
# Runs: C(N,R,I) on DoorKey-5x5 (the warm-up, three modules, Cycle, two value heads) and RND on
# Empty-5x5 with `mixing=paper` (one head), 4096 steps by default, into a temporary directory.
set -euo pipefail
old="${1:?usage: scripts/same-bits.sh OLD_HIRE NEW_HIRE [STEPS]}"
new="${2:?usage: scripts/same-bits.sh OLD_HIRE NEW_HIRE [STEPS]}"
steps="${3:-4096}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
export RAYON_NUM_THREADS=1
fail=0
# Wall-clock fields differ from run to run; everything else must not.
strip() { python3 -c 'import json,sys
for l in open(sys.argv[1]):
    r = json.loads(l); r.pop("sps", None); r.pop("time", None); print(json.dumps(r, sort_keys=True))' "$1"; }
for case in "C(N,R,I)|DoorKey-5x5|" "rnd|Empty-5x5|--set mixing=paper"; do
    IFS='|' read -r spec env extra <<< "$case"
    for threads in 1 2; do
        for side in old new; do
            bin="$old"; [[ $side == new ]] && bin="$new"
            # shellcheck disable=SC2086 # extra is a list of words on purpose
            "$bin" run "$spec" --env "$env" --seed 7 --steps "$steps" --num-envs 8 --threads "$threads" \
                --quiet --out "$tmp/$side" $extra 2> "$tmp/$side.log"
        done
        a="$(find "$tmp/old" -name metrics.jsonl)"; b="$(find "$tmp/new" -name metrics.jsonl)"
        what="$spec on $env, $threads thread(s)"
        if cmp -s <(strip "$a") <(strip "$b"); then echo "same metrics: $what ($(wc -l < "$a") records)"
        else echo "DIFFERENT metrics: $what"; fail=1; fi
        ca="$(dirname "$a")/checkpoints/last"; cb="$(dirname "$b")/checkpoints/last"
        if diff -r "$ca" "$cb" > /dev/null; then echo "same checkpoint: $what ($(find "$ca" -type f | wc -l) files, $(du -sb "$ca" | cut -f1) bytes)"
        else echo "DIFFERENT checkpoint: $what"; diff -rq "$ca" "$cb" | head -5; fail=1; fi
        cmp -s "$(dirname "$a")/config.toml" "$(dirname "$b")/config.toml" || { echo "DIFFERENT config.toml: $what"; fail=1; }
        rm -rf "$tmp/old" "$tmp/new"
    done
done
exit "$fail"

#!/usr/bin/env bash
# Does each reward explore on its own? Intrinsic-only runs (`mode = "intrinsic"`, no extrinsic
# reward) of every config on every env and seed, in the shape of docs/study-minigrid.md §9 (100k
# steps, 16 envs x 128 steps, espeholt networks at latent 128 for the policy and the module, one
# thread), then a table of distinct cells per episode over the last 100 episodes against a
# uniform-random policy's (`hire env coverage`, 1000 episodes).
#
#   scripts/coverage-grid.sh                      # the table of §15: every config, env and seed
#   CONFIGS="e3b icm:first_visit=false" SEEDS="0 1 2" scripts/coverage-grid.sh
#
# A config is a reward's name, or NAME:KEY=VALUE[,KEY=VALUE] for module settings (e.g.
# `icm:first_visit=false`). Variables: CONFIGS, ENVS, SEEDS (space-separated), STEPS, HIRE (a
# binary; otherwise this checkout's release build), OUT (scratch directory for the runs, never
# committed; a run with a `done` marker is skipped, so the grid can be continued).
set -euo pipefail
cd "$(dirname "$0")/.."

# hire's defaults include ICM's first-visit gate and E3B's two switches; `icm:first_visit=false` and
# `e3b:unit_features=false,zero_first=false` are the papers' formulas.
CONFIGS="${CONFIGS:-e3b noveld icm:first_visit=false icm e3b:unit_features=false,zero_first=false pseudocounts ride rnd disagreement}"
ENVS="${ENVS:-MultiRoom-N4-S5 DoorKey-8x8 KeyCorridorS3R3}"
SEEDS="${SEEDS:-0 1 2 3 4}"
STEPS="${STEPS:-100000}"
OUT="${OUT:-target/coverage-grid}"
if [[ -z "${HIRE:-}" ]]; then
    cargo build --release --locked -p hire-cli
    HIRE=target/release/hire
fi
export RAYON_NUM_THREADS=1

for cfg in $CONFIGS; do
    reward="${cfg%%:*}"
    sets=()
    if [[ "$cfg" == *:* ]]; then
        IFS=',' read -ra kvs <<< "${cfg#*:}"
        for kv in "${kvs[@]}"; do sets+=(--set "$reward.$kv"); done
    fi
    for env in $ENVS; do
        for seed in $SEEDS; do
            dir="$OUT/${cfg//[:=,]/_}/$env/seed$seed"
            [[ -f "$dir/done" ]] && continue
            rm -rf "$dir" && mkdir -p "$dir"
            "$HIRE" run "$reward" --env "$env" --steps "$STEPS" --seed "$seed" --num-envs 16 \
                --set num_steps=128 --set network=espeholt --set "$reward.encoder=espeholt" \
                --set "$reward.latent=128" --set mode=intrinsic "${sets[@]}" --threads 1 --quiet \
                --out "$dir/run" > "$dir/log" 2>&1 || { echo "failed: $cfg $env seed $seed (see $dir/log)" >&2; exit 1; }
            printf '%s\t%s\t%s\n' "$cfg" "$env" "$seed" > "$dir/done"
        done
    done
done

# The table: per config and env, cells per episode per seed, their mean with a 95% percentile
# bootstrap CI over seeds, and the ratio to a random policy's.
for env in $ENVS; do
    printf '%s\t%s\n' "$env" "$("$HIRE" env coverage --env "$env" 2>&1 | grep -o '[0-9.]* cells' | head -1 | cut -d' ' -f1)"
done > "$OUT/random.tsv"
python3 - "$OUT" "$CONFIGS" "$ENVS" "$SEEDS" <<'EOF'
import json, pathlib, random, re, sys

out, configs, envs, seeds = pathlib.Path(sys.argv[1]), *(a.split() for a in sys.argv[2:])
rand = dict(line.split("\t") for line in (out / "random.tsv").read_text().splitlines())
print("| env | random | config | cells per episode, per seed | mean [95% CI] | against random |")
print("|---|---|---|---|---|---|")
for env in envs:
    r = float(rand[env])
    for cfg in configs:
        cells = []
        for seed in seeds:
            m = next((out / re.sub(r"[:=,]", "_", cfg) / env / f"seed{seed}" / "run").rglob("metrics.jsonl"))
            cells.append(json.loads(m.read_text().splitlines()[-1])["explore_cells"])
        mean = sum(cells) / len(cells)
        rng = random.Random(0)
        boot = sorted(sum(rng.choices(cells, k=len(cells))) / len(cells) for _ in range(10000))
        lo, hi = boot[249], boot[9749]
        label = re.sub(r"[:,]", " ", cfg)
        per = " / ".join(f"{c:.2f}" for c in cells)
        print(f"| {env} | {r:.2f} | `{label}` | {per} | {mean:.2f} [{lo:.2f}, {hi:.2f}] | {mean / r:.2f}x |")
EOF

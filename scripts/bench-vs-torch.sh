#!/usr/bin/env bash
# One PPO minibatch update (1024 samples, one thread) of the same agent in hire and in PyTorch,
# run in alternating rounds so both see the same machine noise; prints each round and the median
# ratio hire/torch per network.
#
#   scripts/bench-vs-torch.sh [python-with-torch] [rounds]
#
# Needs a Python with torch (`python3 -m venv v && v/bin/pip install torch`); not part of CI.
set -euo pipefail
PY=${1:-python3}
ROUNDS=${2:-5}
cd "$(dirname "$0")/.."
export RAYON_NUM_THREADS=1 OMP_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE
"$PY" -c "import torch" 2>/dev/null || { echo "bench-vs-torch: '$PY' has no torch; pass a Python that has it" >&2; exit 2; }
cargo build --release -q -p hire-ppo --example profile_update
HIRE=target/release/examples/profile_update
for net in minigrid espeholt; do
  rows=()
  for ((r = 1; r <= ROUNDS; r++)); do
    h=$("$HIRE" 1024 "$net" | tail -1)
    t=$("$PY" hire-ppo/benches/torch_update.py --network "$net" --minibatch 1024)
    rows+=("$h|$t")
  done
  printf '%s\n' "${rows[@]}" | "$PY" -c '
import json, statistics, sys
net = sys.argv[1]
ratios = []
for i, line in enumerate(sys.stdin, 1):
    h, t = (json.loads(p) for p in line.strip().split("|"))
    r = h["mean_ms"] / t["mean_ms"]
    ratios.append(r)
    print("%s round %d: hire mean %.1f ms (best %.1f), torch %s mean %.1f ms (best %.1f), hire/torch %.2f"
          % (net, i, h["mean_ms"], h["best_ms"], t["torch"], t["mean_ms"], t["best_ms"], r))
print(f"{net}: median hire/torch {statistics.median(ratios):.2f} over {len(ratios)} rounds")
' "$net"
done

#!/usr/bin/env bash
# The whole training loop, hire against the peer (the authors' PyTorch library in a CleanRL-style
# loop, `peer_ppo_minigrid.py`, a script kept outside this repository), spec by spec in
# alternating runs on MultiRoom-N6 (32 envs x 32 steps, minibatch 256, 'espeholt' networks, one
# thread). Prints both SPS figures and their ratio per row, and the intrinsic-reward seconds over
# the run (peer: irs.watch + irs.compute with its training; hire: reward compute + update).
#
#   scripts/bench-vs-peer.sh <python with torch, rllte-core, minigrid> <peer_ppo_minigrid.py> [steps] [espeholt|minigrid]
#
# `minigrid` swaps the MiniGrid encoder (latent 512; the authors' MiniGrid networks and hire's
# default there) into the policy and every module on both sides: the peer through
# scripts/peer-minigrid-encoder.py, hire through `hire bench --peer --network minigrid`. Its rows
# are the paper's four rewards, C(N,R,I) and S(N,R,I,E).
#
# `HIRE=<binary>` times that hire build instead of building this tree (for a ratio against an older
# build, run alternately on the same machine).
#
# Not part of CI (it needs torch and the peer script).
set -euo pipefail
PY=${1:?python with torch and rllte-core}
PEER=${2:?path to peer_ppo_minigrid.py}
STEPS=${3:-50176}
MODE=${4:-espeholt}
cd "$(dirname "$0")/.."
export RAYON_NUM_THREADS=1 OMP_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE
if [ -z "${HIRE:-}" ]; then
  cargo build --release -q -p hire-cli
  HIRE=target/release/hire
fi
printf '%-10s %10s %10s %7s %12s %12s %7s\n' spec peer_sps hire_sps ratio peer_irs_s hire_irs_s ratio
# hire spec | peer --irs | peer --fusion
case "$MODE" in
  espeholt)
    ROWS=("extrinsic|none|sum" "R|re3|sum" "I|icm|sum" "E|e3b|sum" "N|ngu|sum" "S(R,I)|re3+icm|sum" "S(E,R,N)|e3b+re3+ngu|sum")
    PEER_RUN=("$PY" "$PEER") ;;
  minigrid)
    ROWS=("extrinsic|none|sum" "N|ngu|sum" "R|re3|sum" "I|icm|sum" "E|e3b|sum" "C(N,R,I)|ngu+re3+icm|cycle" "S(N,R,I,E)|ngu+re3+icm+e3b|sum")
    PEER_RUN=("$PY" scripts/peer-minigrid-encoder.py "$PEER") ;;
  *) echo "mode must be espeholt or minigrid, not '$MODE'" >&2; exit 2 ;;
esac
echo "mode $MODE, $STEPS steps per row, load: $(cut -d' ' -f1-3 /proc/loadavg)"
for row in "${ROWS[@]}"; do
  IFS='|' read -r spec irs fusion <<<"$row"
  hire=$("$HIRE" bench --peer --network "$MODE" --steps "$STEPS" --specs "$spec" --json | tail -1)
  peer=$("${PEER_RUN[@]}" --env MiniGrid-MultiRoom-N6-v0 --irs "$irs" --fusion "$fusion" --threads 1 --total-steps "$STEPS" | tail -1)
  "$PY" -c '
import json, sys
spec, h, p = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
pi = p["phase_s"].get("irs_watch", 0) + p["phase_s"].get("irs_compute", 0)
hi = h["reward_compute_s"] + h["reward_update_s"]
r = "%6.1fx" % (pi / hi) if hi > 0 else "     -"
print("%-10s %10.0f %10.0f %6.1fx %12.2f %12.2f %s" % (spec, p["sps"], h["sps"], h["sps"] / p["sps"], pi, hi, r))
' "$spec" "$hire" "$peer"
done

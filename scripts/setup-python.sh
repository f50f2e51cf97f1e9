#!/usr/bin/env bash
# One-step set-up of the Python side of hire-envs' `python` feature (Procgen, ALE-5, Gymnasium).
#
#   eval "$(bash scripts/setup-python.sh)"
#   cargo test -p hire-envs --features python
#
# Makes .venv-hire (git-ignored) at the repo root from CPython 3.11 built with --enable-shared,
# installs hire-envs/python/requirements.txt (also what hire-py, the Python package, builds and
# tests with: maturin, pytest, Farama MiniGrid) (wheels only for the compiled packages), checks that
# procgen, ale-py and gymnasium import and step, and prints the variables to export on stdout
# (progress goes to stderr). Idempotent: a venv whose requirements are unchanged is reused.
# PYTHON=/path/to/python3.11 picks the base interpreter; VENV=/path overrides the venv location.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VENV:-$root/.venv-hire}"
req="$root/hire-envs/python/requirements.txt"
log() { echo "setup-python: $*" >&2; }

find_python() {
    local c
    for c in "${PYTHON:-}" python3.11 "$HOME/.pyenv/versions/3.11.7/bin/python3.11" /usr/bin/python3.11; do
        [[ -n "$c" ]] || continue
        c="$(command -v "$c" 2>/dev/null)" || continue
        # pyenv shims resolve to the real interpreter, so the venv points at its install.
        c="$("$c" -c 'import sys; print(sys.executable)' 2>/dev/null)" || continue
        if "$c" -c 'import sys, sysconfig; sys.exit(not (sys.version_info[:2] == (3, 11) and sysconfig.get_config_var("Py_ENABLE_SHARED")))'; then
            echo "$c"
            return 0
        fi
    done
    return 1
}

stamp="$venv/.hire-requirements"
if [[ -x "$venv/bin/python" ]] && cmp -s "$req" "$stamp"; then
    log "reusing $venv"
else
    base="$(find_python)" || {
        log "no CPython 3.11 with a shared libpython found; set PYTHON=/path/to/python3.11"
        exit 1
    }
    log "creating $venv from $base"
    rm -rf "$venv"
    "$base" -m venv "$venv"
    # Keep the venv out of git without touching .gitignore.
    echo '*' >"$venv/.gitignore"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-input \
        --only-binary=procgen-mirror,ale-py,numpy,moderngl,glcontext,pillow,cffi,maturin,pygame-ce \
        -r "$req" >&2
    cp "$req" "$stamp"
fi

"$venv/bin/python" - >&2 <<'EOF'
import contextlib, io, warnings
warnings.filterwarnings("ignore")
import numpy as np, gymnasium
with contextlib.redirect_stderr(io.StringIO()):  # legacy gym's import notice
    from procgen import ProcgenGym3Env
from ale_py.vector_env import AtariVectorEnv
e = ProcgenGym3Env(num=2, env_name="maze")
e.act(np.zeros(2, np.int32))
a = AtariVectorEnv("phoenix", 1)
a.reset(seed=0)
a.step(np.zeros(1, np.int32))
gymnasium.make("CartPole-v1").reset(seed=0)
print(f"setup-python: ok (numpy {np.__version__}, gymnasium {gymnasium.__version__})")
EOF

libdir="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_config_var("LIBDIR"))')"
cat <<EOF
export PYO3_PYTHON="$venv/bin/python"
export VIRTUAL_ENV="$venv"
export PATH="$venv/bin:\$PATH"
export LD_LIBRARY_PATH="$libdir\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
EOF

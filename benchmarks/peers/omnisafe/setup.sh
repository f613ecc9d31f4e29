#!/usr/bin/env bash
# Make OmniSafe 0.5.0's own virtual environment, benchmarks/peers/omnisafe/.venv, apart from the project's install.
# Idempotent: a second run with the same requirements.txt only re-checks the imports.
#
#   bash benchmarks/peers/omnisafe/setup.sh            # PYTHON=python3.11 by default
#
# Python 3.11 (this machine's python3, Debian bookworm's only python3.x) and not 3.10: Debian bookworm has no
# python3.10 package, and torch 2.13.0's CPU build that this project's machines carry is for Python 3.11 (on 3.10 pip
# would fetch a multi-GB CUDA build). On 3.11 safety-gymnasium 1.0.0 does not import as it is; sg_compat.py (an
# import hook, installed by run.py before `import omnisafe`) fixes that without editing any installed file.
set -euo pipefail

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="$HERE/.venv"
PYTHON="${PYTHON:-python3.11}"
STAMP="$VENV/.installed"
WANT="$(sha256sum "$HERE/requirements.txt" | cut -d' ' -f1)"

if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    echo "setup.sh: $VENV is not a Python 3.11 venv; remove it and run again (PYTHON=python3.11)" >&2
    exit 1
fi

if [ -f "$STAMP" ] && [ "$(cat "$STAMP")" = "$WANT" ]; then
    echo "setup.sh: $VENV is up to date with requirements.txt"
else
    rm -f "$STAMP"
    # torch first and alone, pinned: nothing may pull a CUDA build. Then the whole frozen list, without resolving
    # dependencies (see requirements.txt for why).
    "$VENV/bin/pip" install --quiet --no-deps "$(grep -m1 '^torch==' "$HERE/requirements.txt")"
    "$VENV/bin/pip" install --quiet --no-deps -r "$HERE/requirements.txt"
fi

# The check: OmniSafe imports through the hook, knows the model-based PointGoal1 env, and nothing but safety-gymnasium's
# and gymnasium-robotics' own pins (set aside on purpose, see requirements.txt) is unmet.
(cd "$HERE" && MUJOCO_GL="${MUJOCO_GL:-egl}" "$VENV/bin/python" - <<'EOF'
import sg_compat

assert sg_compat.install(), "the safety-gymnasium hook should be active on Python 3.11"
import omnisafe
import torch
from omnisafe.envs import support_envs

assert "SafetyPointGoal1-v0-modelbased" in support_envs()
assert "+cpu" in torch.__version__, f"torch {torch.__version__} is not a CPU build"
print(f"setup.sh: omnisafe {omnisafe.__version__}, torch {torch.__version__} import fine")
EOF
)
unmet="$("$VENV/bin/pip" check 2>&1 | grep -v -E '^(safety-gymnasium 1\.0\.0|gymnasium-robotics 1\.2\.2) has requirement' || true)"
if [ -n "$unmet" ] && [ "$unmet" != "No broken requirements found." ]; then
    echo "setup.sh: pip check found more than the known pins:" >&2
    echo "$unmet" >&2
    exit 1
fi
echo "$WANT" >"$STAMP"
echo "setup.sh: ready: $VENV/bin/python $HERE/run.py --help"

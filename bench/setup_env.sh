#!/usr/bin/env bash
# Create the benchmark environment .bench-venv at the repository root.
#
#   bash bench/setup_env.sh && .bench-venv/bin/python bench/bench_core.py
#
# It holds dmpctl (editable, from this checkout) and the peers it is compared with,
# movement-primitives 0.9.1 and pydmps 0.2. The peers live only here: they are never
# dependencies of dmpctl itself.
#
# movement-primitives builds a Cython extension (its fast DMP step) from its sdist. Its
# setup.py silently falls back to pure Python when Cython or numpy is missing at build
# time, and pip's isolated build environment has neither, so it is built here with
# --no-build-isolation after Cython, numpy and setuptools are installed in the venv. The
# script checks afterwards that the compiled module imports.
#
# Re-running the script reuses the venv and reinstalls what is missing. Set
# BENCH_PYTHON to choose the interpreter (default: python3.11, else python3).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.bench-venv"
PY_BASE="${BENCH_PYTHON:-$(command -v python3.11 || command -v python3)}"

if ! command -v cc >/dev/null 2>&1 && ! command -v gcc >/dev/null 2>&1; then
    echo "setup_env.sh: a C compiler (cc/gcc) is needed to build movement-primitives" >&2
    exit 1
fi

if [ ! -x "$VENV/bin/python" ]; then
    echo "==> creating $VENV with $PY_BASE"
    "$PY_BASE" -m venv "$VENV"
fi
PY="$VENV/bin/python"

echo "==> build tools"
"$PY" -m pip install --quiet --upgrade "pip>=24" "setuptools>=68,<81" "wheel>=0.42"
"$PY" -m pip install --quiet "Cython>=3.0,<3.3"

echo "==> dmpctl (editable) from $ROOT"
"$PY" -m pip install --quiet -e "$ROOT"

echo "==> peers: movement-primitives 0.9.1 (Cython build), pydmps 0.2"
# movement-primitives declares no install dependencies, but movement_primitives.dmp imports
# pytransform3d (which brings matplotlib); pydmps imports scipy.interpolate (from dmpctl).
"$PY" -m pip install --quiet --no-build-isolation \
    "movement-primitives==0.9.1" "pydmps==0.2" "pytransform3d>=3.14,<3.19" "threadpoolctl>=3.1"

echo "==> checking the installed peers"
"$PY" - <<'EOF'
import importlib.metadata as md

import movement_primitives.dmp as mp_dmp
import pydmps.dmp_discrete  # noqa: F401

try:
    import movement_primitives.dmp_fast  # noqa: F401
except ImportError as exc:
    raise SystemExit(f"movement_primitives was built without its Cython extension: {exc}")
print("movement-primitives", md.version("movement-primitives"),
      "default step:", mp_dmp._dmp.DEFAULT_DMP_STEP_FUNCTION)
print("pydmps", md.version("pydmps"))
print("numpy", md.version("numpy"))
EOF
echo "==> done: run  $VENV/bin/python bench/bench_core.py"

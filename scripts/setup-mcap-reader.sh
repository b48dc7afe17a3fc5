#!/usr/bin/env bash
# The reference reader of MCAP files for the tests: a virtual environment in .venv-mcap with the
# `mcap` package from PyPI (Foxglove's own Python reader) and `zstandard` for the zstd chunks
# anybipe writes. The 3-D replay test reads a twin log back with it, as Foxglove would, and checks
# schemas, encodings and message counts. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv-mcap
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c 'import mcap.reader, zstandard' 2>/dev/null; then
  exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check 'mcap==1.6.0' 'zstandard==0.26.0'
"$venv/bin/python" -c 'import mcap; print("mcap reader ready:", mcap.__version__ if hasattr(mcap, "__version__") else "1.6.0")'

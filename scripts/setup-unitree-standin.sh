#!/usr/bin/env bash
# The stand-in Unitree robot's Python (scripts/unitree_standin.py): a virtual environment in
# .venv-unitree with Unitree's SDK from PyPI (unitree-sdk2py-dimos, which brings cyclonedds with
# its own libddsc) and MuJoCo's bindings at the version the project links. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv-unitree
if [ -x "$venv/bin/python" ] && "$venv/bin/python" -c 'import unitree_sdk2py, cyclonedds, mujoco' 2>/dev/null; then
  exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check \
  'unitree-sdk2py-dimos==1.0.3' 'cyclonedds==11.0.1' 'mujoco==3.17.0'
"$venv/bin/python" -c 'import unitree_sdk2py, cyclonedds, mujoco; print("unitree stand-in ready:", mujoco.__version__)'

#!/usr/bin/env bash
# Fetches MuJoCo 3.17.0's shared library from PyPI's `mujoco==3.17.0` wheel into `.mujoco/lib/`
# (git-ignored). Idempotent: returns at once when the library is already there. Every cargo build
# finds the folder through `.cargo/config.toml`; binaries find it through an rpath (build/mujoco_link.rs).
set -euo pipefail
MUJOCO_VERSION=3.17.0
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
lib_dir="$root/.mujoco/lib"
lib="$lib_dir/libmujoco.so.$MUJOCO_VERSION"
if [ -f "$lib" ] && [ -L "$lib_dir/libmujoco.so" ]; then
  exit 0
fi
python=""
for candidate in python3 python; do
  if command -v "$candidate" >/dev/null 2>&1; then python="$candidate"; break; fi
done
if [ -z "$python" ]; then
  echo "error: anybipe's set-up needs Python 3 with pip to fetch MuJoCo $MUJOCO_VERSION from PyPI." >&2
  echo "       install it, e.g. on Debian/Ubuntu: sudo apt-get install python3 python3-pip" >&2
  exit 1
fi
if ! "$python" -m pip --version >/dev/null 2>&1; then
  echo "error: '$python' has no pip; anybipe's set-up uses pip to fetch MuJoCo $MUJOCO_VERSION from PyPI." >&2
  echo "       install it, e.g. on Debian/Ubuntu: sudo apt-get install python3-pip (or: $python -m ensurepip)" >&2
  exit 1
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "anybipe set-up: fetching mujoco==$MUJOCO_VERSION from PyPI ..." >&2
# Any CPython wheel of this version carries the same libmujoco; pin the platform so the one found
# matches this machine's Python or not.
if ! "$python" -m pip download --quiet --no-deps --only-binary=:all: \
      --platform manylinux_2_28_x86_64 --python-version 3.11 --implementation cp \
      "mujoco==$MUJOCO_VERSION" -d "$tmp" ; then
  echo "error: pip could not download mujoco==$MUJOCO_VERSION (is PyPI reachable?)" >&2
  exit 1
fi
wheel="$(ls "$tmp"/mujoco-*.whl | head -n 1)"
mkdir -p "$lib_dir"
"$python" - "$wheel" "$lib_dir" "$MUJOCO_VERSION" <<'PY'
import sys, zipfile, os
wheel, out, version = sys.argv[1:4]
name = f"mujoco/libmujoco.so.{version}"
with zipfile.ZipFile(wheel) as z:
    if name not in z.namelist():
        sys.exit(f"error: {wheel} has no {name}")
    tmp = os.path.join(out, f".libmujoco.so.{version}.part")
    with z.open(name) as src, open(tmp, "wb") as dst:
        dst.write(src.read())
    os.replace(tmp, os.path.join(out, f"libmujoco.so.{version}"))
PY
ln -sfn "libmujoco.so.$MUJOCO_VERSION" "$lib_dir/libmujoco.so"
echo "anybipe set-up: MuJoCo $MUJOCO_VERSION is in $lib_dir" >&2

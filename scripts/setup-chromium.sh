#!/usr/bin/env bash
# Makes sure a headless Chromium is on PATH for the report test (`anybipe report` renders an HTML
# page; the test loads it in Chromium and reads back the DOM the browser built). Idempotent: returns
# at once when `chromium` (or `chromium-browser`) is there. Otherwise installs Debian's `chromium`
# package with apt-get when it can (root, or sudo without a password); if it cannot, it says what
# to install.
set -euo pipefail
for candidate in chromium chromium-browser; do
  if command -v "$candidate" >/dev/null 2>&1; then exit 0; fi
done
if ! command -v apt-get >/dev/null 2>&1; then
  echo "error: the report test needs a headless Chromium; install the 'chromium' package of your distribution" >&2
  exit 1
fi
sudo=""
if [ "$(id -u)" != 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    sudo="sudo -n"
  else
    echo "error: the report test needs a headless Chromium: run 'sudo apt-get install chromium'" >&2
    exit 1
  fi
fi
echo "anybipe set-up: installing Debian's chromium for the report test ..." >&2
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq >/dev/null
if ! $sudo apt-get install -o DPkg::Lock::Timeout=300 -y -qq --no-install-recommends chromium >/dev/null; then
  echo "error: apt-get could not install chromium (is the Debian mirror reachable?)" >&2
  exit 1
fi

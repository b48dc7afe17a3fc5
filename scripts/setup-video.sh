#!/usr/bin/env bash
# What rollout videos need (anybipe render, anybipe eval --video, the report's videos): ffmpeg
# with libvpx (VP9 in WebM) and an offscreen OpenGL through EGL, which Debian's Mesa packages
# provide in software (llvmpipe) on a machine without a GPU or display. Idempotent: returns at
# once when both are there. Otherwise installs them with apt-get when it can (root, or sudo
# without a password). Videos are optional for a run: when it cannot install them it says what
# to install and exits 0, and the run's report says it has no videos and why.
set -euo pipefail
have_egl() {
  ldconfig -p 2>/dev/null | grep -q 'libEGL_mesa.so' && ldconfig -p 2>/dev/null | grep -q 'libEGL.so.1'
}
if command -v ffmpeg >/dev/null 2>&1 && command -v ffprobe >/dev/null 2>&1 && have_egl; then
  exit 0
fi
packages="ffmpeg libegl1 libegl-mesa0 libgl1-mesa-dri"
if ! command -v apt-get >/dev/null 2>&1; then
  echo "warning: videos need ffmpeg and Mesa's EGL; install them with your distribution's packages ($packages on Debian)" >&2
  exit 0
fi
sudo=""
if [ "$(id -u)" != 0 ]; then
  if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then
    sudo="sudo -n"
  else
    echo "warning: videos need ffmpeg and Mesa's EGL: run 'sudo apt-get install $packages'" >&2
    exit 0
  fi
fi
echo "anybipe set-up: installing ffmpeg and Mesa's EGL for rollout videos ..." >&2
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq >/dev/null || true
# shellcheck disable=SC2086
if ! $sudo apt-get install -o DPkg::Lock::Timeout=300 -y -qq --no-install-recommends $packages >/dev/null; then
  echo "warning: apt-get could not install $packages (is the Debian mirror reachable?); no videos" >&2
fi
exit 0

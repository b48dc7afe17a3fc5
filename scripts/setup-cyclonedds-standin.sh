#!/usr/bin/env bash
# The CycloneDDS 0.10 stand-in robot (scripts/cyclonedds_standin/standin.c): Unitree's SDK2 runs
# CycloneDDS 0.10.x, and so does this stand-in, on Debian's cyclonedds-dev/cyclonedds-tools
# (0.10.2 on bookworm). Installs them with apt-get when idlc or the headers are missing (as root;
# otherwise it says what to install), runs idlc on the messages' IDL, compiles with gcc against
# libddsc into build/cyclonedds-standin/, checks the messages against Unitree's SDK vectors, and
# prints the binary's path and the CycloneDDS version it linked. Idempotent: rebuilds only when a
# source changed.
set -euo pipefail
cd "$(dirname "$0")/.."
src=scripts/cyclonedds_standin
out=build/cyclonedds-standin
bin=$out/standin
vectors=crates/deploy/tests/fixtures/unitree_sdk_vectors.json

have_tools() {
  command -v idlc >/dev/null && [ -f /usr/include/dds/dds.h ] && [ -e /usr/lib/"$(gcc -print-multiarch)"/libddsc.so ]
}
if ! have_tools; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y cyclonedds-dev cyclonedds-tools >/dev/null ||
      { apt-get update >/dev/null && apt-get install -y cyclonedds-dev cyclonedds-tools >/dev/null; }
  else
    echo "the CycloneDDS stand-in needs CycloneDDS 0.10's headers, libddsc and idlc:" >&2
    echo "  sudo apt-get install -y cyclonedds-dev cyclonedds-tools   (Debian bookworm: 0.10.2)" >&2
    exit 1
  fi
  have_tools || { echo "cyclonedds-dev/cyclonedds-tools installed, but idlc or dds/dds.h is still missing" >&2; exit 1; }
fi

# The version: the package's, the headers' and idlc's must all be 0.10.x (the robots' DDS).
pkg=$(dpkg-query -W -f='${Version}' cyclonedds-dev 2>/dev/null || echo unknown)
hdr=$(sed -n 's/^#define DDS_VERSION "\(.*\)"/\1/p' /usr/include/dds/version.h)
idl=$(idlc -v | sed -n 's/.* \([0-9][0-9.]*\)$/\1/p')
case "$hdr" in
  0.10.*) ;;
  *) echo "CycloneDDS $hdr is installed; the stand-in is for 0.10.x, the version Unitree's SDK2 ships" >&2; exit 1 ;;
esac
[ "$idl" = "$hdr" ] || { echo "idlc $idl does not match the CycloneDDS headers $hdr" >&2; exit 1; }

mkdir -p "$out"
stamp=$out/.sources
sources=$(cat "$src/unitree_go.idl" "$src/unitree_hg.idl" "$src/standin.c" "$0" | sha256sum | cut -c1-64)
if [ ! -x "$bin" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$sources $hdr" ]; then
  idlc -o "$out" "$src/unitree_go.idl"
  idlc -o "$out" "$src/unitree_hg.idl"
  gcc -std=gnu11 -O2 -Wall -Wextra -Werror -I"$out" -o "$bin.part" \
    "$src/standin.c" "$out/unitree_go.c" "$out/unitree_hg.c" -lddsc -lpthread -lm
  "$bin.part" --check-vectors "$vectors" >"$out/vectors.txt" ||
    { cat "$out/vectors.txt" >&2; echo "the stand-in's messages differ from Unitree's SDK" >&2; exit 1; }
  mv "$bin.part" "$bin"
  echo "$sources $hdr" >"$stamp"
fi
lib=$(ldd "$bin" | sed -n 's/.*libddsc[^ ]* => \([^ ]*\) .*/\1/p')
real=$(readlink -f "$lib")
echo "cyclonedds stand-in: $PWD/$bin"
echo "linked: $real (CycloneDDS ${real##*.so.}; cyclonedds-dev $pkg, idlc $idl)"
case "${real##*.so.}" in
  0.10.*) ;;
  *) echo "the stand-in links CycloneDDS ${real##*.so.}, not 0.10.x" >&2; exit 1 ;;
esac

#!/usr/bin/env bash
# Installs the Debian packages weavelight builds against, when they are missing:
# Embree 3.13 (the ray-query library), libclang (bindgen reads Embree's header with it) and
# the DejaVu fonts (the text of `weavelight chart`'s PNG and SVG charts).
set -euo pipefail

packages=(libembree-dev libclang-dev fonts-dejavu-core)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  sudo=""
  [ "$(id -u)" -eq 0 ] || sudo="sudo"
  echo "setup: installing ${missing[*]}" >&2
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi
command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust (rustup) first" >&2; exit 1; }

# The second EXR reader the tests check our files with (OpenEXR's own Python bindings).
if ! python3 -c 'import OpenEXR' 2>/dev/null; then
  echo "setup: installing the OpenEXR Python bindings (pip)" >&2
  python3 -m pip install --quiet OpenEXR numpy 2>/dev/null ||
    python3 -m pip install --quiet --break-system-packages OpenEXR numpy
fi

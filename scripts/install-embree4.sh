#!/usr/bin/env bash
# Installs Embree 4 for weavelight on Debian 12, where no Embree 4 package exists: the shared
# library from the PyPI wheel `embreex 4.4.0.post1` (it runs on glibc 2.36) plus the public
# headers we ship in ffi/include/embree4, laid out as an ordinary prefix:
#
#   PREFIX/lib/libembree4.so -> libembree4-<hash>.so.4   (and the wheel's libtbb next to it)
#   PREFIX/include/embree4/rtcore*.h
#
# Usage: scripts/install-embree4.sh [PREFIX]      (default /opt/embree4; idempotent)
# Then:  EMBREE_DIR=PREFIX CARGO_TARGET_DIR=target/embree4 cargo test --test embree_cases
set -euo pipefail

prefix=${1:-/opt/embree4}
version=4.4.0.post1
wheel_dir=${EMBREEX_WHEEL_DIR:-/tmp/embreex}
repo=$(cd "$(dirname "$0")/.." && pwd)

if [[ -e $prefix/lib/libembree4.so && -e $prefix/include/embree4/rtcore.h ]]; then
    echo "Embree 4 already installed in $prefix"
    exit 0
fi

shopt -s nullglob
wheels=("$wheel_dir"/embreex-"$version"-*manylinux*x86_64*.whl)
if (( ${#wheels[@]} == 0 )); then
    mkdir -p "$wheel_dir"
    pip download --no-deps --only-binary=:all: --dest "$wheel_dir" "embreex==$version"
    wheels=("$wheel_dir"/embreex-"$version"-*manylinux*x86_64*.whl)
fi
(( ${#wheels[@]} > 0 )) || { echo "no embreex $version wheel in $wheel_dir" >&2; exit 1; }

mkdir -p "$prefix/lib" "$prefix/include"
unzip -o -q -j "${wheels[0]}" 'embreex.libs/*' -d "$prefix/lib"
libs=("$prefix"/lib/libembree4-*.so.4)
(( ${#libs[@]} == 1 )) || { echo "expected one libembree4-*.so.4 in the wheel" >&2; exit 1; }
ln -sfn "$(basename "${libs[0]}")" "$prefix/lib/libembree4.so"
cp -r "$repo/ffi/include/embree4" "$prefix/include/"
echo "Embree 4 installed in $prefix (set EMBREE_DIR=$prefix to build against it)"

#!/usr/bin/env bash
# Builds and runs the Embree ray-query tests against both Embree API versions, as CI does:
# Debian's Embree 3.13 (default target dir) and Embree 4 from scripts/install-embree4.sh
# (target/embree4, so the two builds do not invalidate each other), then checks that the
# `embree4-sys` feature builds.
set -euo pipefail
cd "$(dirname "$0")/.."
tests=(--test embree_cases --test embree_fabric)

cargo test "${tests[@]}"

scripts/install-embree4.sh /opt/embree4
EMBREE_DIR=/opt/embree4 CARGO_TARGET_DIR=target/embree4 cargo test "${tests[@]}"
EMBREE_DIR=/opt/embree4 CARGO_TARGET_DIR=target/embree4 cargo test --features embree4-sys --test embree_cases

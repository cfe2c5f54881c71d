#!/usr/bin/env bash
# The whole test suite, on a fresh Debian 12 machine or an old one:
#  1. installs what is missing (Debian's Embree 3.13 and libclang; Embree 4 from the PyPI wheel);
#  2. runs every test against Debian's Embree 3.13 with the kernels Embree picks for this CPU,
#     then again with Embree forced to AVX2 and to SSE4.2 (WEAVELIGHT_EMBREE_CONFIG=isa=…), so a
#     CPU without AVX-512 (or without AVX2) cannot surprise it;
#  3. builds the crate again against Embree 4 in the same target directory (only this crate is
#     rebuilt: the FFI is all that differs), runs every test there, and the ray-query tests
#     again with AVX2;
#  4. checks that the `embree4-sys` feature builds (the benchmarks are compiled by
#     `cargo clippy --all-targets` in .ci/run).
# Each step prints its wall time. The larger runs (a million cross-check rays and the like)
# are `#[ignore]`d here: `cargo test --release -- --ignored` runs them.
#
# Usage: scripts/test.sh [--quick]   (--quick: Embree 3.13 with the default kernels only)
set -euo pipefail
cd "$(dirname "$0")/.."

quick=false
[[ ${1:-} == --quick ]] && quick=true

started=$SECONDS
step() {
    local name=$1 t0=$SECONDS
    shift
    echo "== step: $name" >&2
    "$@"
    echo "== step: $name: $((SECONDS - t0)) s (total $((SECONDS - started)) s)" >&2
}

# Every leg builds into the one target directory; switching EMBREE_DIR reruns build.rs and
# rebuilds weavelight alone.
unset CARGO_TARGET_DIR EMBREE_DIR WEAVELIGHT_EMBREE_CONFIG

step "install dependencies" scripts/setup-deps.sh
$quick || step "install Embree 4" scripts/install-embree4.sh /opt/embree4 >&2

step "build (Embree 3.13)" cargo test --no-run --quiet
step "tests, Embree 3.13, default kernels" cargo test --quiet
if ! $quick; then
    step "tests, Embree 3.13, isa=avx2" env WEAVELIGHT_EMBREE_CONFIG=isa=avx2 cargo test --quiet
    step "tests, Embree 3.13, isa=sse4.2" env WEAVELIGHT_EMBREE_CONFIG=isa=sse4.2 cargo test --quiet

    export EMBREE_DIR=/opt/embree4
    step "build (Embree 4)" cargo test --no-run --quiet
    step "tests, Embree 4, default kernels" cargo test --quiet
    ray_tests=()
    for t in tests/embree_*.rs tests/crosscheck*.rs tests/reference_cases.rs tests/cli_check.rs; do
        ray_tests+=(--test "$(basename "$t" .rs)")
    done
    step "ray-query tests, Embree 4, isa=avx2" \
        env WEAVELIGHT_EMBREE_CONFIG=isa=avx2 cargo test --quiet --lib "${ray_tests[@]}"
    step "build with the embree4-sys feature" cargo build --quiet --features embree4-sys
fi
echo "== all tests passed in $((SECONDS - started)) s" >&2

#!/usr/bin/env bash
# The whole test suite, on a fresh Debian 12 machine or an old one:
#  1. installs what is missing (Debian's Embree 3.13 and libclang; Embree 4 from the PyPI wheel);
#  2. runs every test against Debian's Embree 3.13;
#  3. builds again against Embree 4 (its own target dir) and runs the ray-query tests there, so
#     both Embree API versions are tested; and checks the `embree4-sys` feature builds.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup-deps.sh
scripts/install-embree4.sh /opt/embree4 >&2

echo "== tests against Embree 3.13 (Debian)" >&2
cargo test
cargo test --benches --no-run   # benchmarks compile (run by hand: docs/BENCHMARKS.md)

echo "== ray-query tests against Embree 4" >&2
ray_tests=()
for t in tests/embree_*.rs tests/crosscheck*.rs tests/reference_cases.rs tests/cli_check.rs; do
  [ -e "$t" ] && ray_tests+=(--test "$(basename "$t" .rs)")
done
export EMBREE_DIR=/opt/embree4 CARGO_TARGET_DIR=target/embree4
cargo test --lib -- rays::
cargo test "${ray_tests[@]}"
cargo build --features embree4-sys

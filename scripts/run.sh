#!/usr/bin/env bash
# The main job: the paper's red and green plain weave under the sun and the clear sky (Hosek–
# Wilkie; --no-sky for the sun alone) at 12:00 and 17:00 (Moscow,
# 21 June 2026), from above and from 45° oblique, as linear EXR with L1/L2/L3, yarn id, depth
# and normal layers, plus sRGB PNG previews, in out/. Extra arguments go to `weavelight render`
# (e.g. `scripts/run.sh --width 512 --height 512`). The weave is baked in memory first (F cached
# in ~/.cache/weavelight/, see the README), so the images carry the full L1 + L2 + L3.
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup-deps.sh
cargo build --release --quiet
target/release/weavelight render weaves/paper.toml \
  --times 12:00,17:00 --view top,oblique --out out "$@"

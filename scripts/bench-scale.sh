#!/usr/bin/env bash
# How build, bake and render grow with the fabric: for each weave, the wall time and peak
# resident memory of `weave info` (the geometry), `bake` (one sun position, 12:00) and `render`
# of that bake (1024 × 1024, top view), each a separate process timed by /usr/bin/time, then
# the three in one process (`render WEAVE` with the same bake flags: it builds the geometry
# once, bakes in memory and renders), with the F cache warm (a first bake fills it). Prints one
# tab-separated row per weave and stage (peak memory in MiB); docs/bench/scale.md holds the
# latest figures.
#
#   [WEAVELIGHT_BIN=PATH] scripts/bench-scale.sh [--bake-args "ARGS"] [--limit-gb N] [WEAVE ...]
#
# --bake-args: more flags for the timed bake (e.g. "--uv-spacing 1 --l3-rays 0 --no-sky" for a
# coarse bake of a large draft; default: the bake's defaults); --limit-gb: the address
# space each process may take (default 14), so a fabric too large for the machine fails with
# an allocation error instead of pushing the machine into swap. Default weaves: a 25-yarn
# draft, the paper's 40 yarns and a 641 × 641 draft (1282 yarns) from ../shared/data/wif/good.
set -euo pipefail
cd "$(dirname "$0")/.."

bake_args=()
limit_gb=14
while [[ $# -gt 0 ]]; do
    case $1 in
        --bake-args) read -r -a bake_args <<<"$2"; shift 2 ;;
        --limit-gb) limit_gb=$2; shift 2 ;;
        *) break ;;
    esac
done
drafts=../shared/data/wif/good
weaves=("$@")
if [[ ${#weaves[@]} -eq 0 ]]; then
    weaves=("$drafts/many color single treadles.wif" weaves/paper.toml "$drafts/multi-byte liftplan.wif")
fi

# WEAVELIGHT_BIN: another build to measure (e.g. an older commit's, for a before/after pair
# on the same machine and day); by default this tree's release build.
if [[ -n ${WEAVELIGHT_BIN:-} ]]; then
    W=$WEAVELIGHT_BIN
else
    cargo build --release --quiet
    W=$PWD/target/release/weavelight
fi
work=$(mktemp -d /tmp/weavelight-scale.XXXXXX)
trap 'rm -rf "$work"' EXIT
export WEAVELIGHT_CACHE_DIR=$work/cache

# Runs "$@" under the memory limit; prints "seconds<TAB>peak MB<TAB>exit status".
measure() {
    local status=0
    (ulimit -v $((limit_gb * 1024 * 1024)); /usr/bin/time -f "%e %M" -o "$work/time" "$@" \
        >"$work/out" 2>"$work/err") || status=$?
    read -r seconds kb <"$work/time" || { seconds=NaN; kb=0; }
    [[ $seconds == Command* ]] && read -r seconds kb < <(tail -n 1 "$work/time")
    printf '%s\t%d\t%s\n' "$seconds" $((kb / 1024)) "$status"
}

printf 'weave\tyarns\tstage\tseconds\tpeak_MiB\texit\n'
for weave in "${weaves[@]}"; do
    name=$(basename "$weave")
    yarns=$("$W" weave info "$weave" --json 2>/dev/null | python3 -c 'import json,sys; print(json.load(sys.stdin)["yarns"])')
    printf '%s\t%s\tgeometry (weave info)\t%s\n' "$name" "$yarns" "$(measure "$W" --quiet weave info "$weave")"
    # F depends on the materials, radii and photons, not on the cells: a coarse bake without L3
    # or sky fills the cache for the timed one.
    "$W" --quiet bake "$weave" --uv-spacing 1 --l3-rays 0 --no-sky --times 12:00 \
        --out "$work/warm.bake" >/dev/null 2>&1 || true
    printf '%s\t%s\tbake (1 sun)\t%s\n' "$name" "$yarns" \
        "$(measure "$W" --quiet bake "$weave" "${bake_args[@]}" --times 12:00 --out "$work/b.bake")"
    if [[ -f $work/b.bake ]]; then
        printf '%s\t%s\trender 1024² (top)\t%s\n' "$name" "$yarns" \
            "$(measure "$W" --quiet render "$work/b.bake" --times 12:00 --view top \
                --width 1024 --height 1024 --out "$work/img")"
    else
        printf '%s\t%s\trender 1024² (top)\tnot run: no bake\n' "$name" "$yarns"
    fi
    printf '%s\t%s\tbuild + bake + render, one process\t%s\n' "$name" "$yarns" \
        "$(measure "$W" --quiet render "$weave" "${bake_args[@]}" --times 12:00 --view top \
            --width 1024 --height 1024 --out "$work/img1")"
    rm -f "$work/b.bake"
done

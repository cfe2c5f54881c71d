#!/usr/bin/env bash
# The catalogue bake on a real Slurm: a single-node cluster on this machine (scripts/slurm/
# cluster.sh; installs slurm-wlm and munge when missing; root), a catalogue of 3 fabrics × 4
# sun positions planned into 6 units, submitted as an array job with its dependent merge
# (scripts/slurm/submit.sh), one array index cancelled on purpose. The merge must name that
# unit; it is resubmitted from the merge's report (merged this time by an array of one task per
# file), and every merged bake file must equal the single-machine bake (`bake --catalogue`)
# byte for byte; so must the merge of the same catalogue planned by yarn ranges
# (`--max-unit-yarns 8`). Exits non-zero on any failure; stops
# the daemons it started and removes its files (KEEP=1 keeps them).
#
#   scripts/slurm/test.sh        # WEAVELIGHT=path/to/binary to test a given build (one that
#                                # does not run is replaced by a fresh debug build)
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$PWD
started=$SECONDS

if [[ -n ${WEAVELIGHT:-} ]] && ! "$WEAVELIGHT" --version >/dev/null 2>&1; then
    echo "slurm test: $WEAVELIGHT does not run here; building weavelight" >&2
    WEAVELIGHT=""
fi
if [[ -z ${WEAVELIGHT:-} ]]; then
    cargo build --quiet --bin weavelight
    WEAVELIGHT=${CARGO_TARGET_DIR:-$repo/target}/debug/weavelight
fi
export WEAVELIGHT=$(realpath "$WEAVELIGHT")
W=$WEAVELIGHT

tmp=$(mktemp -d /tmp/weavelight-slurm-test.XXXXXX)
source scripts/slurm/cluster.sh
cleanup() {
    local status=$?
    cluster_stop
    if [[ -n ${KEEP:-} || $status != 0 ]] && [[ -d $tmp ]]; then
        echo "slurm test: files kept in $tmp" >&2
        [[ $status != 0 && -d $tmp/cluster/log ]] && tail -n 20 "$tmp"/cluster/log/*.log >&2 || true
    else
        rm -rf "$tmp"
    fi
    exit "$status"
}
trap cleanup EXIT
fail() { echo "slurm test: FAIL: $*" >&2; exit 1; }
# Waits until job $1 has left the queue (at most $2 seconds).
wait_job() {
    local i
    for ((i = 0; i < $2 * 5; i++)); do
        [[ -z $(squeue -h -j "$1" -o %i 2>/dev/null) ]] && return 0
        sleep 0.2
    done
    squeue >&2
    fail "job $1 still queued after $2 s"
}

cluster_start "$tmp/cluster"

work=$tmp/work
mkdir -p "$work/weaves"
cp weaves/twill-2-2.toml weaves/basket-2.toml weaves/satin-5.toml "$work/weaves/"
cat >"$work/catalogue.toml" <<'TOML'
# Cheap parameters: the test is about the batch, not the light.
[bake]
photons = 256
l3_rays = 4
uv_spacing_mm = 0.04

[suns]
dates = ["2026-06-21"]
times = ["10:00"]
ranges = [{ from = "12:00", to = "16:00", every = "02:00" }]

[[place]]
name = "moscow"
lat = 55.7558
lon = 37.6173
utc_offset = 3

[[fabric]]
weave = "weaves/twill-2-2.toml"
[[fabric]]
weave = "weaves/basket-2.toml"
[[fabric]]
weave = "weaves/satin-5.toml"
TOML
cd "$work"

t=$SECONDS
"$W" bake --catalogue catalogue.toml --out single --cache-dir "$tmp/single-cache" --threads 2 --quiet
echo "slurm test: single-machine bake $((SECONDS - t)) s" >&2

"$W" bake --plan catalogue.toml --out plan.json --suns-per-unit 2 --json >plan-report.json
grep -q '"units":6' plan-report.json || fail "expected 6 units: $(cat plan-report.json)"

export WEAVELIGHT_CACHE_DIR=$tmp/shared-cache
t=$SECONDS
mapfile -t jobs < <("$repo/scripts/slurm/submit.sh" plan.json dist)
array_job=${jobs[0]} merge_job=${jobs[1]}
victim=5
state=$(squeue -h -r -j "${array_job}_$victim" -o %T)
[[ $state == PENDING ]] || fail "unit $victim was $state, not pending, when it was to be cancelled"
scancel "${array_job}_$victim"
echo "slurm test: array job $array_job, merge job $merge_job; cancelled ${array_job}_$victim" >&2
wait_job "$array_job" 300
wait_job "$merge_job" 30
merge_state=$(scontrol show job "$merge_job" | sed -n 's/.*JobState=\([A-Z_]*\).*/\1/p')
[[ $merge_state != COMPLETED ]] || fail "the merge ran although unit $victim was cancelled"
[[ ! -e dist/units/unit-00000$victim.bake ]] || fail "the cancelled unit wrote its file"
echo "slurm test: first round $((SECONDS - t)) s; merge job $merge_state" >&2

set +e
"$W" bake --merge plan.json --out dist --json >merge-report.json 2>merge-errors.txt
status=$?
set -e
[[ $status == 3 ]] || fail "the merge exited $status, expected 3 (a unit missing): $(cat merge-errors.txt)"
resubmit=$(sed -n 's/.*"resubmit_array":"\([^"]*\)".*/\1/p' merge-report.json)
[[ $resubmit == "$victim" ]] || fail "the merge asked to resubmit '$resubmit', expected $victim"
grep -q "unit $victim (satin-5 × moscow 2026-06-21, 14:00–16:00 (2 sun positions)): missing" merge-errors.txt \
    || fail "the merge did not name unit $victim: $(cat merge-errors.txt)"

t=$SECONDS
# The merge this time as an array of tasks, one per bake file.
"$repo/scripts/slurm/submit.sh" plan.json dist --array "$resubmit" --merge-array --wait >/dev/null \
    || fail "the resubmitted unit or its merge failed: $(cat dist/slurm/logs/*.out)"
echo "slurm test: resubmission and merge $((SECONDS - t)) s" >&2

"$W" bake --plan plan.json --unit 0 --out dist --json | grep -q '"status":"done"' \
    || fail "running a finished unit again was not a no-op"

n=0
for f in single/*/*.bake; do
    cmp "$f" "dist/${f#single/}" || fail "dist/${f#single/} differs from the single-machine $f"
    n=$((n + 1))
done
((n == 3)) || fail "expected 3 bake files, found $n"

# The same catalogue with every fabric split by yarn ranges (at most 8 baked yarns a unit):
# the array of range units and its merge write the same files again.
"$W" bake --plan catalogue.toml --out plan-yarns.json --suns-per-unit 2 --max-unit-yarns 8 --json \
    >plan-yarns-report.json
units=$(sed -n 's/.*"units":\([0-9]*\).*/\1/p' plan-yarns-report.json)
((units > 6)) || fail "expected the yarn split to make more than 6 units: $(cat plan-yarns-report.json)"
t=$SECONDS
"$repo/scripts/slurm/submit.sh" plan-yarns.json dist-yarns --wait >/dev/null \
    || fail "the yarn-range units or their merge failed: $(cat dist-yarns/slurm/logs/*.out)"
ls dist-yarns/units/*.part >/dev/null 2>&1 || fail "no yarn-range unit wrote a bake part"
for f in single/*/*.bake; do
    cmp "$f" "dist-yarns/${f#single/}" || fail "dist-yarns/${f#single/} (yarn ranges) differs from $f"
done
echo "slurm test: $units yarn-range units and their merge $((SECONDS - t)) s, the same bytes" >&2
echo "slurm test: OK: $n merged bake files equal the single-machine bake byte for byte ($((SECONDS - started)) s)" >&2

#!/usr/bin/env bash
# Throughput of the catalogue bake on this machine's single-node Slurm (docs/bench/slurm.md):
# fabric × sun positions per minute with 1, 2 and 4 array tasks at once, the single-machine
# bake for comparison, and each task's overheads (plan, start, F, merge). Release binary,
# `weavelight bake`'s default parameters, 4 shipped weaves × 4 sun positions in units of 2.
# Run it on an otherwise idle machine; it prints a Markdown report.
#
#   cargo build --release && scripts/slurm/bench.sh      # WEAVELIGHT=… for another binary
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$PWD
W=$(realpath "${WEAVELIGHT:-${CARGO_TARGET_DIR:-$repo/target}/release/weavelight}")
export WEAVELIGHT=$W
tmp=$(mktemp -d /tmp/weavelight-slurm-bench.XXXXXX)
source scripts/slurm/cluster.sh
trap 'cluster_stop; rm -rf "$tmp"' EXIT
# Four task slots on the node, whatever its cores: the 4-task row oversubscribes 2 cores.
SLURM_TEST_CPUS=4 cluster_start "$tmp/cluster"

work=$tmp/work
mkdir -p "$work/weaves"
fabrics=(paper twill-2-2 basket-2 satin-5)
for f in "${fabrics[@]}"; do cp "weaves/$f.toml" "$work/weaves/"; done
{
    echo '[suns]'
    echo 'dates = ["2026-06-21"]'
    echo 'ranges = [{ from = "10:00", to = "16:00", every = "02:00" }]'
    for f in "${fabrics[@]}"; do printf '[[fabric]]\nweave = "weaves/%s.toml"\n' "$f"; done
} >"$work/catalogue.toml"
cd "$work"
now() { date +%s.%N; }
json_num() { sed -n "s/.*\"$1\":\([0-9.e+-]*\).*/\1/p"; }

echo "## Catalogue: ${#fabrics[@]} fabrics × 4 sun positions, units of 2 suns"
echo
t=$(now)
"$W" bake --catalogue catalogue.toml --out single --cache-dir "$tmp/single-cache" --json >single.json
single_s=$(echo "$(now) - $t" | bc)
t=$(now)
"$W" bake --catalogue catalogue.toml --out single --cache-dir "$tmp/single-cache" --json >single-cached.json
single_cached_s=$(echo "$(now) - $t" | bc)

echo "| run | tasks at once × threads | wall s | fabric × sun positions per minute | mean unit s | F baked s (first tasks) | F from cache s | merge s | all equal to single-machine |"
echo "|---|---|---|---|---|---|---|---|---|"
printf '| single machine, F baked | 1 × 2 | %.1f | %.1f | | | | | |\n' "$single_s" "$(echo "16 * 60 / $single_s" | bc -l)"
printf '| single machine, F cached | 1 × 2 | %.1f | %.1f | | | | | |\n' "$single_cached_s" "$(echo "16 * 60 / $single_cached_s" | bc -l)"
for k in 1 2 4; do
    cpus=$((k == 1 ? 2 : 1))
    plan_t=$(now)
    "$W" bake --plan catalogue.toml --out "plan-$k.json" --suns-per-unit 2 --max-cpus-per-task $cpus --task-minutes 0.01 >/dev/null
    plan_s=$(echo "$(now) - $plan_t" | bc)
    out=dist-$k
    t=$(now)
    WEAVELIGHT_CACHE_DIR=$tmp/cache-$k "$repo/scripts/slurm/submit.sh" "plan-$k.json" "$out" --max-running $k --wait >/dev/null
    wall=$(echo "$(now) - $t" | bc)
    units=$(cat "$out"/slurm/logs/unit-*.out)
    mean_unit=$(echo "$units" | json_num seconds | awk '{s += $1; n++} END {printf "%.2f", s / n}')
    f_baked=$(echo "$units" | grep '"cached":false' | sed -n 's/.*"bssrdf_s":\([0-9.e+-]*\).*/\1/p' | awk '{s += $1; n++} END {if (n) printf "%.2f (%d)", s / n, n; else printf "–"}')
    f_cached=$(echo "$units" | grep -v '"cached":false' | sed -n 's/.*"bssrdf_s":\([0-9.e+-]*\).*/\1/p' | awk '{s += $1; n++} END {if (n) printf "%.3f (%d)", s / n, n; else printf "–"}')
    merge_s=$(cat "$out"/slurm/logs/merge-*.out | json_num seconds)
    same=yes
    for f in single/*/*.bake; do cmp -s "$f" "$out/${f#single/}" || same=NO; done
    printf '| Slurm array (plan %.2f s) | %d × %d | %.1f | %.1f | %s | %s | %s | %.2f | %s |\n' \
        "$plan_s" "$k" "$cpus" "$wall" "$(echo "16 * 60 / $wall" | bc -l)" "$mean_unit" "$f_baked" "$f_cached" "$merge_s" "$same"
done
echo
t=$(now)
for i in 1 2 3 4 5; do "$W" bake --plan plan-1.json --unit 0 --out dist-1 --quiet; done
noop=$(echo "($(now) - $t) / 5" | bc -l)
t=$(now)
for i in 1 2 3 4 5; do srun -N1 -n1 -c1 true; done
srun_s=$(echo "($(now) - $t) / 5" | bc -l)
printf 'A finished unit run again (process start, plan read, unit file checked): %.3f s. ' "$noop"
printf 'An empty Slurm step on this node (`srun true`): %.3f s.\n' "$srun_s"
echo
# One fabric × a whole day of 48 sun positions as one unit: the unit of the extrapolation.
printf '[suns]\ndates = ["2026-06-21"]\nranges = [{ from = "05:00", to = "20:40", every = "00:20" }]\n[[fabric]]\nweave = "weaves/paper.toml"\n' >day.toml
"$W" bake --plan day.toml --out day.json --json >day-plan.json
/usr/bin/time -f '%e %U %S %M' -o day-unit.time "$W" bake --plan day.json --unit 0 --out day --cache-dir "$tmp/cache-1" --json >day-unit.json
/usr/bin/time -f '%e %U %S %M' -o day-merge.time "$W" bake --merge day.json --out day --json >day-merge.json
read -r e u s m <day-unit.time
read -r me mu ms mm <day-merge.time
printf 'One unit of paper × 48 sun positions (05:00–20:40 every 20 min, F from the cache), 2 threads: %.1f s wall, %.1f CPU s, %.0f MB peak; unit file %s bytes; its merge %.2f s wall, %.2f CPU s, %.0f MB peak. Plan of it: %s s.\n' \
    "$e" "$(echo "$u + $s" | bc)" "$(echo "$m / 1024" | bc -l)" "$(stat -c %s day/units/unit-000000.bake)" "$me" "$(echo "$mu + $ms" | bc)" "$(echo "$mm / 1024" | bc -l)" "$(json_num seconds <day-plan.json)"
echo "F files: $(ls "$tmp/cache-1" | wc -l) in the cache, $(stat -c %s "$tmp/cache-1"/bssrdf-*.safetensors | head -n 1) bytes each."
echo
echo "Load while measuring (uptime): $(uptime | sed 's/.*load average/load average/')"

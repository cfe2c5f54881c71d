#!/usr/bin/env bash
# Prints scripts/k8s/bake-job.yaml filled in from a bake plan: the Indexed Job of its units and
# the merge Job (two YAML documents; apply the first, wait for it, then the second).
#
#   scripts/k8s/job.sh PLAN.json IMAGE CLAIM > jobs.yaml
set -euo pipefail
(($# == 3)) || { sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }
plan=$1 image=$2 claim=$3
plan_value() {
    local v
    v=$(sed -n "s/^ *\"$1\": *\"\{0,1\}\([^\",]*\)\"\{0,1\},\{0,1\} *$/\1/p" "$plan" | head -n 1)
    [[ -n $v ]] || { echo "job.sh: $plan has no \"$1\": not a bake plan?" >&2; exit 1; }
    echo "$v"
}
array=$(plan_value array)
units=$((${array#0-} + 1))
sed -e "s/\bUNITS\b/$units/g" -e "s/\bCPUS\b/$(plan_value cpus_per_task)/g" \
    -e "s/MEM_MB/$(plan_value mem_mb)/g" -e "s|\bIMAGE\b|$image|g" -e "s|\bCLAIM\b|$claim|g" \
    "$(dirname "$0")/bake-job.yaml" | grep -v '^#   \|^# Fill\|^#$'

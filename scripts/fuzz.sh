#!/usr/bin/env bash
# The fuzz suite (docs/FUZZING.md): AFL++ through `cargo afl`, on the stable toolchain.
#  1. installs what is missing: cargo-afl (crates.io), AFL++ built from the source cargo-afl
#     ships (`cargo afl config --build`), a C toolchain from Debian's packages if there is none;
#  2. builds the instrumented driver `weavelight-fuzz` and the `weavelight` CLI (one build);
#  3. makes the seed corpora: the weave files of weaves/, the WIF drafts of weaves/ and
#     ../shared/data/wif/ (else tests/data/wif/), and a tiny bake and BSSRDF file made by the
#     CLI (made anew each run, so a new file format needs nothing but this script);
#  4. runs each target for the time given, at most --jobs at once, with a 5 s timeout and a
#     2 GB memory limit per execution (a hang or an allocation over either is a finding);
#  5. prints executions, executions per second, crashes and hangs per target (fuzzer_stats)
#     and exits non-zero if any target found a crash or a hang.
#
# Usage: scripts/fuzz.sh [--seconds N | --hours H] [--jobs J] [--resume] [TARGET…]
#   --seconds N  each target's run, seconds (default 30)
#   --hours H    each target's run, hours (a long pass)
#   --jobs J     targets fuzzed at once (default 1; each is one process on one core)
#   --resume     continue the corpora of an earlier run instead of starting from the seeds
#   TARGET       weave-toml, wif, bake, bssrdf, geometry (default: all)
# Work directory: $FUZZ_DIR (default: $CARGO_TARGET_DIR/fuzz, else target/fuzz): seeds in
# seeds/TARGET, AFL++'s output (queue, crashes, hangs, fuzzer_stats) in out/TARGET/default.
# A finding is replayed with `$TARGET_DIR/release/weavelight-fuzz TARGET FILE`.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD

seconds=30
jobs=1
resume=false
targets=()
while (($#)); do
    case $1 in
    --seconds) seconds=$2; shift 2 ;;
    --hours) seconds=$(awk "BEGIN { printf \"%d\", $2 * 3600 }"); shift 2 ;;
    --jobs) jobs=$2; shift 2 ;;
    --resume) resume=true; shift ;;
    -h | --help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
    esac
done
((${#targets[@]})) || targets=(weave-toml wif bake bssrdf geometry)

target_dir=${CARGO_TARGET_DIR:-$repo/target}
fuzz_dir=${FUZZ_DIR:-$target_dir/fuzz}
started=$SECONDS
step() {
    local name=$1 t0=$SECONDS
    shift
    echo "== fuzz: $name" >&2
    "$@"
    echo "== fuzz: $name: $((SECONDS - t0)) s (total $((SECONDS - started)) s)" >&2
}

# The afl crate's version in Cargo.lock: cargo-afl must be the same release.
afl_version=$(awk '/^name = "afl"$/ { getline; gsub(/[^0-9.]/, ""); print; exit }' Cargo.lock)

install() {
    if ! command -v cc >/dev/null || ! command -v make >/dev/null; then
        apt-get update -qq && apt-get install -y -qq build-essential >/dev/null
    fi
    if ! cargo afl --version 2>/dev/null | grep -q "cargo-afl $afl_version"; then
        cargo install --quiet --locked cargo-afl --version "$afl_version"
    fi
    # AFL++ itself, once per toolchain; "already built" is the usual answer.
    local log
    if ! log=$(cargo afl config --build 2>&1); then
        grep -q "already built" <<<"$log" || { echo "$log" >&2; return 1; }
    fi
}

build() {
    cargo afl build --quiet --release --features fuzz --bin weavelight-fuzz --bin weavelight
}

seeds() {
    local s=$fuzz_dir/seeds cli=$target_dir/release/weavelight f
    rm -rf "$s"
    mkdir -p "$s"/{weave-toml,wif,bake,bssrdf,geometry}
    cp weaves/*.toml "$s/weave-toml/"
    local wifs=$repo/../shared/data/wif
    [[ -d $wifs ]] || wifs=$repo/tests/data/wif
    # The names have spaces: copy each to a plain name.
    local i=0
    while IFS= read -r -d '' f; do
        cp "$f" "$s/wif/draft-$((i++)).wif"
    done < <(find "$wifs" weaves -name '*.wif' -print0 | sort -z)
    cp "$s"/weave-toml/*.toml "$s"/wif/*.wif "$s/geometry/"
    # And each pattern weave at 3 × 3 yarns: the fuzzer mutates small fabrics many times faster
    # (a 3 × 3 plain weave builds in ~0.7 ms in this build, the 20 × 20 paper's scene in ~33 ms).
    for f in weaves/*.toml; do
        grep -q '^count = ' "$f" &&
            sed 's/^count = [0-9]*/count = 3/' "$f" >"$s/geometry/small-$(basename "$f")"
    done
    # A 2 × 2 plain weave baked with few photons, one sun, no L3; the smallest F grid.
    local tmp=$fuzz_dir/make-seeds
    rm -rf "$tmp"
    mkdir -p "$tmp"
    sed 's/count = 20/count = 2/' weaves/paper.toml >"$tmp/tiny.toml"
    "$cli" --quiet --threads 1 bake "$tmp/tiny.toml" --out "$s/bake/tiny.bake" --photons 64 \
        --l3-rays 0 --times 12:00 --uv-spacing 0.2 --cache-dir "$tmp/cache"
    "$cli" --quiet --threads 1 bake-bssrdf --output "$s/bssrdf/tiny.safetensors" --photons 16 \
        --theta-l 2 --phi-l 2 --theta-v 1 --phi-v 2 --du 2 --dv 2
    rm -rf "$tmp"
}

# One target for $seconds: 5 s timeout, 2 GB memory limit, cmplog from the same binary.
fuzz_one() {
    local t=$1 out=$fuzz_dir/out/$1 input=$fuzz_dir/seeds/$1
    if $resume && [[ -d $out/default/queue ]]; then
        input=-
    else
        rm -rf "$out"
    fi
    mkdir -p "$out"
    AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 AFL_NO_UI=1 \
        AFL_NO_AFFINITY=1 AFL_QUIET=1 \
        WEAVELIGHT_FUZZ_SCRATCH=$fuzz_dir/scratch RAYON_NUM_THREADS=1 \
        nice -n 10 cargo afl fuzz -V "$seconds" -t 5000 -m 2048 -c 0 \
        -i "$input" -o "$out" -- "$target_dir/release/weavelight-fuzz" "$t" \
        >"$out.log" 2>&1 || { echo "fuzz.sh: afl-fuzz $t failed:" >&2; tail -20 "$out.log" >&2; return 1; }
}

fuzz_all() {
    local running=0 t failed=0
    mkdir -p "$fuzz_dir/scratch"
    for t in "${targets[@]}"; do
        fuzz_one "$t" &
        if ((++running >= jobs)); then
            wait -n || failed=1
            ((running--))
        fi
    done
    while ((running--)); do wait -n || failed=1; done
    rm -rf "$fuzz_dir/scratch"
    return $failed
}

stat_of() { awk -F' *: *' -v k="$2" '$1 == k { print $2 }' "$1"; }

report() {
    local t stats found=0
    printf '%-11s %14s %10s %9s %8s %6s %10s\n' target execs execs/s seconds crashes hangs corpus
    for t in "${targets[@]}"; do
        stats=$fuzz_dir/out/$t/default/fuzzer_stats
        if [[ ! -f $stats ]]; then
            printf '%-11s no fuzzer_stats\n' "$t"
            found=1
            continue
        fi
        local execs secs crashes hangs
        execs=$(stat_of "$stats" execs_done)
        secs=$(stat_of "$stats" run_time)
        crashes=$(stat_of "$stats" saved_crashes)
        hangs=$(stat_of "$stats" saved_hangs)
        printf '%-11s %14s %10s %9s %8s %6s %10s\n' "$t" "$execs" \
            "$(awk -v e="$execs" -v s="$secs" 'BEGIN { printf "%.0f", (s > 0 ? e / s : 0) }')" \
            "$secs" "$crashes" "$hangs" "$(stat_of "$stats" corpus_count)"
        if ((crashes + hangs)); then
            found=1
            echo "  findings: $fuzz_dir/out/$t/default/{crashes,hangs}/" >&2
        fi
    done
    return $found
}

step "install cargo-afl and AFL++" install
step "instrumented build" build
step "seed corpora" seeds
step "fuzz ${targets[*]} for ${seconds} s each, $jobs at once" fuzz_all
report

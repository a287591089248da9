#!/usr/bin/env bash
# Benchmark of the team-size scaling of the in-process simulator: wall time of
# `marlas sim` for MARLAS against the independent policy (which runs no teammate filters), side
# by side in one run, in a release build, with the reef field and every robot starting in the
# upper-left cell, H = 200. Also prints the brain-step figures (mean and p99 per robot step).
#
#   scripts/bench-scale.sh              # N = 40 on 80x80 and N = 100 on 180x180, best of 3
#   REPEAT=1 scripts/bench-scale.sh     # one run each
#   SETTINGS="20 80x80" scripts/bench-scale.sh          # settings "N HxW", comma-separated
#   NO_BRAIN=1 scripts/bench-scale.sh   # skip the brain-step benchmark
#   BASE=/path/to/old/marlas BASE_BENCH=/path/to/old/brain_step scripts/bench-scale.sh
#                                       # before/after: each setting also with the other build's
#                                       # binaries, runs interleaved (same machine load)
#   NO_BUILD=1 BIN=target/release/marlas scripts/bench-scale.sh   # use a built binary
#   FLAGS="--seed 3" scripts/bench-scale.sh                          # more flags for every run
#   MARLAS_FLAGS="--policy other.bin" scripts/bench-scale.sh         # more flags for MARLAS's runs
set -euo pipefail
cd "$(dirname "$0")/.."
[ -n "${NO_BUILD:-}" ] || cargo build --release -p marlas-launch --bin marlas --quiet
bin=${BIN:-target/release/marlas}
base=${BASE:-}
repeat=${REPEAT:-3}
reef=${REEF:-$(cd .. && pwd)/shared/data/andros_reef_lum_50.csv}
[ -f "$reef" ] || reef=/work/shared/data/andros_reef_lum_50.csv
[ -f "$reef" ] || { echo "reef field not found: set REEF=path/to/andros_reef_lum_50.csv" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

now() { date +%s%N; }

# Best wall time in ns, the CPU time (user + system, s) of that run and the peak RSS in MiB of
# `$1 sim` with the other flags. On a shared machine the CPU time is the steadier figure.
best() {
    local exe=$1 b=0 ns cpu=0 rss=0
    shift
    for _ in $(seq "$repeat"); do
        local t0 t1
        t0=$(now)
        /usr/bin/time -f '%M %U %S' -o "$out/rss" "$exe" sim "$@" --out "$out/sim" >/dev/null ||
            { echo "bench-scale: failed: $exe sim $*" >&2; return 1; }
        t1=$(now)
        ns=$((t1 - t0))
        if [ "$b" -eq 0 ] || [ "$ns" -lt "$b" ]; then
            b=$ns
            read -r rss cpu <<<"$(awk '{ printf "%.0f %.2f", $1 / 1024, $2 + $3 }' "$out/rss")"
        fi
    done
    echo "$b $cpu $rss"
}

row() {
    local label=$1 exe=$2
    shift 2
    read -r -a mflags <<<"${MARLAS_FLAGS:-}"
    local mb ib
    mb=$(best "$exe" "$@" --controller marlas "${mflags[@]}")
    ib=$(best "$exe" "$@" --controller independent)
    read -r m m_cpu m_rss <<<"$mb"
    read -r i i_cpu i_rss <<<"$ib"
    printf '%-14s %-6s %5s %9.2f %9.2f %6.2fx %9s %9s %6.2fx %10s %9s\n' "$setting_label" "$label" "$repeat" \
        "$(awk -v ns="$m" 'BEGIN { print ns / 1e9 }')" "$(awk -v ns="$i" 'BEGIN { print ns / 1e9 }')" \
        "$(awk -v a="$m" -v b="$i" 'BEGIN { print a / b }')" "$m_cpu" "$i_cpu" \
        "$(awk -v a="$m_cpu" -v b="$i_cpu" 'BEGIN { print (b > 0 ? a / b : 0) }')" "$m_rss" "$i_rss"
}

printf '%-14s %-6s %5s %9s %9s %7s %9s %9s %7s %10s %9s\n' setting build runs marlas_s indep_s ratio \
    marlas_cpu indep_cpu cpu_rat marlas_MiB indep_MiB
IFS=, read -r -a settings <<<"${SETTINGS:-40 80x80,100 180x180}"
for setting in "${settings[@]}"; do
    read -r n size <<<"$setting"
    setting_label="N=$n $size"
    read -r -a extra <<<"${FLAGS:-}"
    flags=(--field "$reef" --size "$size" --agents "$n" --start corner --horizon 200 "${extra[@]}")
    [ -z "$base" ] || row before "$base" "${flags[@]}"
    row this "$bin" "${flags[@]}"
done
echo "ratio is marlas_s / indep_s, cpu_rat the same in CPU seconds (targets: <= 2x at N=40 80x80;"
echo "marlas_s <= 30 at N=100 180x180)."
if [ -z "${NO_BRAIN:-}" ]; then
    if [ -n "${BASE_BENCH:-}" ]; then
        echo "before:"
        "$BASE_BENCH" --bench
    fi
    [ -z "${BASE_BENCH:-}" ] || echo "this:"
    cargo bench -p marlas-launch --bench brain_step --quiet 2>/dev/null
fi

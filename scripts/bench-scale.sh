#!/usr/bin/env bash
# Benchmark of the team-size scaling of the in-process simulator (issue 14): wall time of
# `marlas sim` for MARLAS against the independent policy (which runs no teammate filters), side
# by side in one run, in a release build, with the reef field and every robot starting in the
# upper-left cell, H = 200. Also prints the brain-step figures (mean and p99 per robot step).
#
#   scripts/bench-scale.sh              # N = 40 on 80x80 and N = 100 on 180x180, best of 3
#   REPEAT=1 scripts/bench-scale.sh     # one run each
#   SETTINGS="20 80x80" scripts/bench-scale.sh
#   NO_BRAIN=1 scripts/bench-scale.sh   # skip the brain-step benchmark
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -p marlas-launch --bin marlas --quiet
bin=target/release/marlas
repeat=${REPEAT:-3}
reef=${REEF:-$(cd .. && pwd)/shared/data/andros_reef_lum_50.csv}
[ -f "$reef" ] || reef=/work/shared/data/andros_reef_lum_50.csv
[ -f "$reef" ] || { echo "reef field not found: set REEF=path/to/andros_reef_lum_50.csv" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

now() { date +%s%N; }

# Best wall time in ns and the peak RSS in MiB of `marlas sim` with the given flags.
best() {
    local b=0 ns
    for _ in $(seq "$repeat"); do
        local t0 t1
        t0=$(now)
        /usr/bin/time -f '%M' -o "$out/rss" "$bin" sim "$@" --out "$out/sim" >/dev/null
        t1=$(now)
        ns=$((t1 - t0))
        if [ "$b" -eq 0 ] || [ "$ns" -lt "$b" ]; then b=$ns; fi
    done
    echo "$b $(awk '{ printf "%.0f", $1 / 1024 }' "$out/rss")"
}

printf '%-14s %5s %10s %10s %7s %10s %10s\n' setting runs marlas_s indep_s ratio marlas_MiB indep_MiB
for setting in ${SETTINGS:-"40 80x80" "100 180x180"}; do
    read -r n size <<<"$setting"
    flags=(--field "$reef" --size "$size" --agents "$n" --start corner --horizon 200)
    read -r m m_rss <<<"$(best "${flags[@]}" --controller marlas)"
    read -r i i_rss <<<"$(best "${flags[@]}" --controller independent)"
    printf '%-14s %5s %10.2f %10.2f %6.2fx %10s %10s\n' "N=$n $size" "$repeat" \
        "$(awk -v ns="$m" 'BEGIN { print ns / 1e9 }')" "$(awk -v ns="$i" 'BEGIN { print ns / 1e9 }')" \
        "$(awk -v a="$m" -v b="$i" 'BEGIN { print a / b }')" "$m_rss" "$i_rss"
done
echo "ratio is marlas_s / indep_s (targets: <= 2.5x at N=40 80x80; marlas_s <= 60 at N=100 180x180)."
if [ -z "${NO_BRAIN:-}" ]; then
    cargo bench -p marlas-launch --bench brain_step --quiet 2>/dev/null
fi

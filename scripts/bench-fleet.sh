#!/usr/bin/env bash
# Benchmark of fleet sizes, side by side in one run (release builds): what a robot's teammates
# cost as the team grows, with the shipped policy and its rules (bounded teammate tracking), or
# with POLICY=file, a MARLAS policy file and the rules it records (exact tracking: a file with
# rules.forget = 0, e.g. `git show a48ba51:agent/policies/marlas.bin > exact.bin`).
#
#   1. N = 40 on 80x80 (reef, corner, H = 200): MARLAS against the independent policy, wall
#      and CPU time, best of REPEAT (scripts/bench-scale.sh);
#   2. N = 100 on 180x180 (reef, corner): in process (wall, peak RSS), then as processes with
#      `marlas run` (ticks/s, robots' median and largest peak RSS, coordinator CPU, whether it
#      equals the sim) (scripts/bench-many.sh);
#   3. N = 500 on 300x300 (mixture field, random starts) in process: wall, CPU, peak RSS;
#   4. the brain step at 80x80, N = 20 (mean, p99) (launch/benches/brain_step.rs).
#
#   scripts/bench-fleet.sh                      # everything (about 20 minutes on 2 cores)
#   SKIP="run 500" scripts/bench-fleet.sh       # leave parts out: 40 100 run 500 brain
#   NO_BUILD=1 BIN=target/release scripts/bench-fleet.sh
#   POLICY=exact.bin scripts/bench-fleet.sh     # another MARLAS policy file and its rules
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${BIN:-target/release}
skip=" ${SKIP:-} "
policy=()
[ -z "${POLICY:-}" ] || policy=(--policy "$POLICY")
if [ -z "${NO_BUILD:-}" ]; then
    if [[ $skip == *" run "* ]]; then
        nice -n 5 cargo build --release -p marlas-launch --no-default-features --bin marlas --quiet
    else
        nice -n 5 cargo build --release --workspace --bins --quiet
    fi
fi
reef=${REEF:-$(cd .. && pwd)/shared/data/andros_reef_lum_50.csv}
[ -f "$reef" ] || reef=/work/shared/data/andros_reef_lum_50.csv
[ -f "$reef" ] || { echo "reef field not found: set REEF=path/to/andros_reef_lum_50.csv" >&2; exit 1; }
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
wants() { [[ $skip != *" $1 "* ]]; }
secs() { awk -v ns="$1" 'BEGIN { printf "%.1f", ns / 1e9 }'; }

echo "== MARLAS policy: ${POLICY:-shipped} =="

if wants 40; then
    echo "-- N=40 80x80: MARLAS against independent (in process)"
    NO_BUILD=1 NO_BRAIN=1 BIN="$bin/marlas" SETTINGS="40 80x80" REPEAT="${REPEAT:-3}" \
        MARLAS_FLAGS="${policy[*]}" scripts/bench-scale.sh
fi
if wants 100; then
    echo "-- N=100 180x180 in process and as processes"
    if wants run; then
        NO_BUILD=1 BIN="$bin" N=100 SIZE=180x180 \
            FLAGS="--field $reef --start corner ${policy[*]}" scripts/bench-many.sh || true
    else
        t0=$(date +%s%N)
        /usr/bin/time -f '%M %U %S' -o "$out/t100" "$bin/marlas" sim --field "$reef" --size 180x180 \
            --agents 100 --start corner --horizon 200 "${policy[@]}" --out "$out/s100" >/dev/null
        read -r rss u s <"$out/t100"
        printf '  sim wall %s s, CPU %.1f s, peak RSS %.0f MiB\n' "$(secs $(($(date +%s%N) - t0)))" \
            "$(awk -v u="$u" -v s="$s" 'BEGIN { print u + s }')" "$(awk -v k="$rss" 'BEGIN { print k / 1024 }')"
    fi
fi
if wants 500; then
    echo "-- N=500 300x300 in process (mixture field, random starts, H = 200)"
    t0=$(date +%s%N)
    # The memory estimate keeps l full-grid belief-map slots per robot (15.4 GiB); the run's peak
    # is about 8 GiB (docs/PERFORMANCE.md), so the limit is raised: MAX_MEMORY=... sets it.
    /usr/bin/time -f '%M %U %S' -o "$out/t500" timeout 3600 "$bin/marlas" sim --size 300x300 --agents 500 \
        --start random --horizon 200 --max-memory "${MAX_MEMORY:-20G}" "${policy[@]}" --out "$out/s500" >/dev/null
    read -r rss u s <"$out/t500"
    printf '  sim wall %s s, CPU %.1f s, peak RSS %.0f MiB\n' "$(secs $(($(date +%s%N) - t0)))" \
        "$(awk -v u="$u" -v s="$s" 'BEGIN { print u + s }')" "$(awk -v k="$rss" 'BEGIN { print k / 1024 }')"
fi
if wants brain; then
    echo "-- brain step at 80x80, N = 20 (fastest of BENCH_REPEAT per step)"
    # The bench runs the shipped network under ModelConfig's default rules; BENCH_FORGET=T
    # sets rules.forget.
    BENCH_ONLY=80 nice -n 5 cargo bench -p marlas-launch --no-default-features --bench brain_step --quiet 2>/dev/null
fi
echo "targets: N=40 ratio <= 2x; N=100 sim <= 30 s, run median RSS <= 20 MB, run <= 1.5x sim;"
echo "N=500 <= 10 min and 8 GB; brain step 80x80 mean <= 100 us, p99 <= 3x mean."

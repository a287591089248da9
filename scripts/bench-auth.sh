#!/usr/bin/env bash
# Overhead of authentication + access control on `marlas run` (release): the same episode with
# the default (per-run credentials, the router's access rules) and with --insecure, alternated
# so machine load hits both alike. Prints, for each, the best and median wall time of the whole
# launch and the median ticks/s of the tick loop (runtime.json), then the overhead.
#
#   scripts/bench-auth.sh                  # N = 20, 80x80, H = 200, 5 runs each
#   REPEAT=9 ARGS="--agents 5 --size 30x30" scripts/bench-auth.sh
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${BIN:-target/release}
[ -x "$bin/marlas" ] || { echo "bench-auth: no $bin/marlas (cargo build --release --workspace --bins)" >&2; exit 2; }
repeat=${REPEAT:-5}
read -r -a args <<<"${ARGS:---agents 20 --size 80x80}"
args+=(--horizon 200)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
now() { date +%s%N; }
for mode in secure insecure; do : >"$out/$mode.wall"; : >"$out/$mode.tps"; done
for _ in $(seq "$repeat"); do
    for mode in secure insecure; do
        extra=(); [ "$mode" = insecure ] && extra=(--insecure)
        t0=$(now)
        "$bin/marlas" run "${args[@]}" "${extra[@]}" --out "$out/$mode" >/dev/null 2>&1
        t1=$(now)
        echo $((t1 - t0)) >>"$out/$mode.wall"
        jq .ticks_per_second "$out/$mode/runtime.json" >>"$out/$mode.tps"
    done
done
if ! cmp -s "$out/secure/trajectories.csv" "$out/insecure/trajectories.csv"; then
    echo "bench-auth: the two runs differ" >&2
    exit 1
fi
stat() { sort -n "$1" | awk '{ v[NR] = $1 } END { printf "%s %s", v[1], v[int((NR + 1) / 2)] }'; }
printf '%-9s %6s %10s %10s %12s\n' mode runs best_s median_s median_tick/s
for mode in secure insecure; do
    read -r best med <<<"$(stat "$out/$mode.wall")"
    read -r _ tps <<<"$(stat "$out/$mode.tps")"
    printf '%-9s %6s %10.3f %10.3f %12.1f\n' "$mode" "$repeat" "$(echo "$best / 1000000000" | bc -l)" \
        "$(echo "$med / 1000000000" | bc -l)" "$tps"
    eval "${mode}_med=$med ${mode}_tps=$tps"
done
# shellcheck disable=SC2154
echo "overhead: wall $(echo "scale=1; 100 * ($secure_med - $insecure_med) / $insecure_med" | bc)% (median), \
tick loop $(echo "scale=1; 100 * ($insecure_tps - $secure_tps) / $insecure_tps" | bc)% (median ticks/s)"

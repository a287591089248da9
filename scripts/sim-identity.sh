#!/usr/bin/env bash
# Checks that two builds of `marlas` give byte-identical trajectories.csv and summary.json on a
# set of simulations (controllers, sizes, team sizes, l, the reef field with a corner start, two
# rasters with nodata cells):
#
#   scripts/sim-identity.sh /path/to/old/marlas target/release/marlas
#
# Prints one line per simulation that differs (or fails) and "identical: K of K" at the end;
# exits non-zero when any differs.
set -u
old=$1 new=$2
reef=${REEF:-$(cd "$(dirname "$0")/../.." && pwd)/shared/data/andros_reef_lum_50.csv}
[ -f "$reef" ] || reef=/work/shared/data/andros_reef_lum_50.csv
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
total=0 same=0
run() {
    local name=$1
    shift
    total=$((total + 1))
    if ! "$old" sim "$@" --out "$out/a" >/dev/null 2>&1 || ! "$new" sim "$@" --out "$out/b" >/dev/null 2>&1; then
        echo "FAILED $name: $*"
    elif cmp -s "$out/a/trajectories.csv" "$out/b/trajectories.csv" && cmp -s "$out/a/summary.json" "$out/b/summary.json"; then
        same=$((same + 1))
    else
        echo "DIFFERS $name: $*"
    fi
    rm -rf "$out/a" "$out/b"
}
for seed in 3 11; do
    for c in marlas lookahead maxima independent marlas-blind; do
        run "5-30x30-$c-$seed" --agents 5 --size 30x30 --controller "$c" --seed "$seed"
    done
    run "20-80x80-$seed" --agents 20 --size 80x80 --seed "$seed"
    run "12-45x60-l20-$seed" --agents 12 --size 45x60 --seed "$seed" --history-len 20
done
if [ -f "$reef" ]; then
    run "40-80x80-reef-corner" --agents 40 --size 80x80 --field "$reef" --start corner --seed 3
    run "8-40x40-reef" --agents 8 --size 40x40 --field "$reef" --seed 5
fi
# Fields with nodata cells (walls), where the move rule and the planners' move tables matter.
data=$(dirname "$reef")
for f in meuse_rd.tif lux_elev_wgs84.tif; do
    if [ -f "$data/$f" ]; then
        for c in marlas lookahead; do
            run "10-$f-$c" --agents 10 --field "$data/$f" --controller "$c" --seed 4
        done
    fi
done
echo "identical: $same of $total"
[ "$same" -eq "$total" ]

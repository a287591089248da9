#!/usr/bin/env bash
# CPU time (user + system) and peak RSS of `marlas sim` for MARLAS and the independent policy,
# two builds side by side, runs alternated (base marlas, new marlas, base independent, new
# independent, repeated), so both builds see the same machine load. Prints every run, then per
# build the minimum and median CPU seconds of each controller, their ratio and the peak RSS.
# On a shared machine CPU time is steadier than wall time; the load average is printed too.
#
#   scripts/bench-ratio.sh /path/to/base/marlas target/release/marlas
#   RUNS=3 SETTING="--agents 20 --size 80x80" scripts/bench-ratio.sh OLD NEW
set -euo pipefail
base=$1 new=$2
runs=${RUNS:-5}
reef=${REEF:-$(cd "$(dirname "$0")/../.." && pwd)/shared/data/andros_reef_lum_50.csv}
[ -f "$reef" ] || reef=/work/shared/data/andros_reef_lum_50.csv
# shellcheck disable=SC2206
setting=(${SETTING:---field $reef --size 80x80 --agents 40 --start corner --horizon 200 --seed 1})
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
echo "setting: ${setting[*]}"
echo "load before: $(uptime | sed 's/.*load average: //')"
for i in $(seq "$runs"); do
    for c in marlas independent; do
        for b in base new; do
            exe=$base
            [ "$b" = new ] && exe=$new
            /usr/bin/time -f '%U %S %M' -o "$out/t" "$exe" sim "${setting[@]}" --controller "$c" --out "$out/sim" >/dev/null
            read -r u s m <"$out/t"
            cpu=$(awk -v u="$u" -v s="$s" 'BEGIN { printf "%.2f", u + s }')
            echo "$b $c $cpu $((m / 1024))" >>"$out/all"
            echo "run $i $b $c: ${cpu} s CPU, $((m / 1024)) MiB"
        done
    done
done
echo "load after: $(uptime | sed 's/.*load average: //')"
stat() { # build controller -> "min median maxrss"
    awk -v b="$1" -v c="$2" '$1 == b && $2 == c { print $3, $4 }' "$out/all" | sort -n |
        awk '{ v[NR] = $1; if ($2 > r) r = $2 } END { m = (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2; print v[1], m, r }'
}
printf '%-5s %12s %12s %12s %12s %10s %10s %9s %9s\n' build marlas_min marlas_med indep_min indep_med ratio_min ratio_med marlasMiB indepMiB
for b in base new; do
    read -r mmin mmed mrss <<<"$(stat $b marlas)"
    read -r imin imed irss <<<"$(stat $b independent)"
    printf '%-5s %12s %12s %12s %12s %9.2fx %9.2fx %9s %9s\n' "$b" "$mmin" "$mmed" "$imin" "$imed" \
        "$(awk -v a="$mmin" -v b="$imin" 'BEGIN { print a / b }')" "$(awk -v a="$mmed" -v b="$imed" 'BEGIN { print a / b }')" \
        "$mrss" "$irss"
done

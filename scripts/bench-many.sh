#!/usr/bin/env bash
# Benchmark of many robot processes: one `marlas run` of N robots over Zenoh
# against `marlas sim` of the same episode, in a release build, side by side: wall time of each
# and their ratio, ticks per second of the run's tick loop, resident memory per robot process
# (VmHWM, reported by each robot as it stops: largest and median), the coordinator's CPU time
# and peak RSS, and whether trajectories.csv and summary.json are byte-identical.
#
#   scripts/bench-many.sh                     # N = 100 on 180x180, H = 200, mog, random starts
#   N=40 SIZE=80x80 scripts/bench-many.sh
#   H=100 ROUTERS=3 scripts/bench-many.sh     # over 3 routers
#   BIN=target/release NO_BUILD=1 scripts/bench-many.sh
#   FLAGS="--field reef.csv --start corner" scripts/bench-many.sh
#
# The launcher's deadline is raised (DEADLINE_MS, 20000) because 100 processes on 2 cores can
# take longer than the default 2 s for one tick's decisions; a run that misses any is reported.
# So is the Zenoh lease (LEASE_MS, 5000; default 1000): with 100 busy processes on 2 cores a
# process can go a second without being scheduled, and its link (and token) would be dropped.
# And the robots' wait for their teammates' histories (HISTORY_WAIT_MS, 10000; default 1000):
# at N = 100 a robot's history can leave a second late when 100 filter updates share 2 cores,
# and a decision without it could differ from `marlas sim`.
# SKIP_SIM=1 with OUT=DIR reuses the sim outputs and timing of an earlier call into DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${BIN:-target/release}
[ -n "${NO_BUILD:-}" ] || nice -n 5 cargo build --release --workspace --bins --quiet
n=${N:-100}
size=${SIZE:-180x180}
h=${H:-200}
routers=${ROUTERS:-1}
deadline=${DEADLINE_MS:-20000}
lease=${LEASE_MS:-5000}
wait_ms=${HISTORY_WAIT_MS:-10000}
read -r -a extra <<<"${FLAGS:-}"
out=${OUT:-$(mktemp -d)}
mkdir -p "$out"
[ -n "${OUT:-}" ] || trap 'rm -rf "$out"' EXIT

now() { date +%s%N; }
secs() { awk -v ns="$1" 'BEGIN { printf "%.1f", ns / 1e9 }'; }
flags=(--agents "$n" --size "$size" --horizon "$h" "${extra[@]}")

if [ -n "${SKIP_SIM:-}" ] && [ -f "$out/sim.ns" ]; then
    sim_ns=$(cat "$out/sim.ns")
else
    t0=$(now)
    /usr/bin/time -f '%M %U %S' -o "$out/sim.time" timeout 3600 "$bin/marlas" sim "${flags[@]}" --out "$out/sim" >/dev/null
    sim_ns=$(($(now) - t0))
    echo "$sim_ns" >"$out/sim.ns"
fi
t1=$(now)
/usr/bin/time -f '%M %U %S' -o "$out/run.time" timeout 3600 "$bin/marlas" run "${flags[@]}" \
    --routers "$routers" --deadline-ms "$deadline" --lease-ms "$lease" \
    --history-wait-ms "$wait_ms" --out "$out/run" >"$out/run.log" 2>&1 || {
    echo "bench-many: marlas run failed:" >&2
    tail -20 "$out/run.log" >&2
    exit 1
}
t2=$(now)
run_ns=$((t2 - t1))
same=no
if cmp -s "$out/sim/trajectories.csv" "$out/run/trajectories.csv" &&
    cmp -s "$out/sim/summary.json" "$out/run/summary.json"; then same=yes; fi
rt="$out/run/runtime.json"
hwm_max=$(jq '[.agent_stats[].vm_hwm_kib] | max / 1024' "$rt")
hwm_median=$(jq '[.agent_stats[].vm_hwm_kib] | sort | .[length / 2 | floor] / 1024' "$rt")
read -r sim_rss sim_user sim_sys _ <"$out/sim.time"

printf 'setting: N=%s %s H=%s routers=%s %s\n' "$n" "$size" "$h" "$routers" "${FLAGS:-}"
printf '  sim wall          %8s s   (%.1f ticks/s, peak RSS %.0f MiB, CPU %.1f s)\n' "$(secs $sim_ns)" \
    "$(awk -v ns=$sim_ns -v h="$h" 'BEGIN { print h / (ns / 1e9) }')" "$(awk -v k="$sim_rss" 'BEGIN { print k / 1024 }')" \
    "$(awk -v u="$sim_user" -v s="$sim_sys" 'BEGIN { print u + s }')"
printf '  run wall          %8s s   (whole launch: processes, sessions, %s ticks, outputs)\n' "$(secs $run_ns)" "$h"
printf '  run / sim         %8.2f x\n' "$(awk -v r=$run_ns -v s=$sim_ns 'BEGIN { print r / s }')"
read -r _ run_user run_sys <"$out/run.time"
printf '  CPU run / sim     %8.2f x   (all processes of the run: %.1f s)\n' \
    "$(awk -v u="$run_user" -v s="$run_sys" -v a="$sim_user" -v b="$sim_sys" 'BEGIN { print (u + s) / (a + b) }')" \
    "$(awk -v u="$run_user" -v s="$run_sys" 'BEGIN { print u + s }')"
printf '  run tick loop     %8.1f ticks/s (startup %.1f s, tick mean %.1f ms, p99 %.1f ms)\n' \
    "$(jq .ticks_per_second "$rt")" "$(jq .startup_seconds "$rt")" "$(jq .tick_millis.mean "$rt")" \
    "$(jq .tick_millis.p99 "$rt")"
printf '  agent peak RSS    %8.1f MiB largest, %.1f MiB median (VmHWM of %s robots)\n' "$hwm_max" "$hwm_median" \
    "$(jq '.agent_stats | length' "$rt")"
printf '  coordinator       %8.1f s CPU (%.0f %% of the run), peak RSS %.1f MiB\n' "$(jq .coordinator_cpu_seconds "$rt")" \
    "$(jq -r --arg ns "$run_ns" '.coordinator_cpu_seconds / ($ns | tonumber / 1e9) * 100' "$rt")" \
    "$(jq '.coordinator_vm_hwm_kib / 1024' "$rt")"
printf '  missed actions    %8s, robots lost %s\n' "$(jq .missed_actions "$rt")" "$(jq '.robots_lost | length' "$rt")"
printf '  same as sim       %8s (trajectories.csv, summary.json)\n' "$same"
[ "$same" = yes ]

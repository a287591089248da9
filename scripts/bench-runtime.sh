#!/usr/bin/env bash
# Benchmark of the distributed runtime (`marlas run`: N robot processes and a coordinator over
# Zenoh) against the in-process simulator (`marlas sim`), in a release build: wall time and
# ticks per second of a 200-tick episode, bytes per history message, and resident memory per
# robot process (VmHWM from /proc/<pid>/status, reported by each robot as it stops).
#
#   scripts/bench-runtime.sh            # N = 5 on 30x30 and N = 20 on 80x80
#   REPEAT=5 scripts/bench-runtime.sh   # best of 5 instead of 3
#   NO_BUILD=1 BIN=dir scripts/bench-runtime.sh   # the binaries already built in dir
set -euo pipefail
cd "$(dirname "$0")/.."
[ -n "${NO_BUILD:-}" ] || cargo build --release --workspace --bins --quiet
bin=${BIN:-target/release}
repeat=${REPEAT:-3}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

now() { date +%s%N; }
secs() { awk -v ns="$1" 'BEGIN { printf "%.3f", ns / 1e9 }'; }

printf '%-16s %-4s %9s %9s %10s %10s %12s %14s %14s %5s\n' setting runs sim_s run_s \
    sim_tick/s run_tick/s history_B agent_hwm_MiB coord_hwm_MiB same
for setting in "5 30x30" "20 80x80"; do
    read -r n size <<<"$setting"
    flags=(--agents "$n" --size "$size" --horizon 200)
    best_sim=0 best_run=0
    for _ in $(seq "$repeat"); do
        t0=$(now); "$bin/marlas" sim "${flags[@]}" --out "$out/sim" >/dev/null; t1=$(now)
        "$bin/marlas" run "${flags[@]}" --out "$out/run" >/dev/null; t2=$(now)
        s=$((t1 - t0)) r=$((t2 - t1))
        if [ "$best_sim" -eq 0 ] || [ "$s" -lt "$best_sim" ]; then best_sim=$s; fi
        if [ "$best_run" -eq 0 ] || [ "$r" -lt "$best_run" ]; then best_run=$r; fi
    done
    same=no
    if cmp -s "$out/sim/trajectories.csv" "$out/run/trajectories.csv" &&
        cmp -s "$out/sim/summary.json" "$out/run/summary.json"; then same=yes; fi
    rt="$out/run/runtime.json"
    printf '%-16s %-4s %9s %9s %10.0f %10.0f %12.1f %14.1f %14.1f %5s\n' \
        "N=$n $size" "$repeat" "$(secs $best_sim)" "$(secs $best_run)" \
        "$(awk -v ns=$best_sim 'BEGIN { print 200 / (ns / 1e9) }')" \
        "$(awk -v ns=$best_run 'BEGIN { print 200 / (ns / 1e9) }')" \
        "$(jq '.history_bytes_mean' "$rt")" \
        "$(jq '.agent_vm_hwm_kib_max / 1024' "$rt")" \
        "$(jq '.coordinator_vm_hwm_kib / 1024' "$rt")" "$same"
    jq -c '{ticks_per_second_in_loop: .ticks_per_second, tick_millis, startup_seconds, missed_actions}' "$rt"
done
echo "run_s is the whole launch: processes started, sessions opened, 200 ticks, outputs written."
echo "history_B is the postcard HistoryMsg payload; agent_hwm_MiB the largest robot's peak RSS."

#!/usr/bin/env bash
# Unplanned failures, measured: RUNS times `marlas run --agents 5`, with 2 robots SIGKILLed and
# 1 SIGSTOPped (resumed with SIGCONT 3 s later) at seeded random ticks (run r uses seed 1000+r).
# A run counts as good when it exits 0, completes the horizon, and its summary.json lists exactly
# the 3 victims as failed (2 robots finished). Prints one line per run and the count.
#
#   scripts/crash-soak.sh [RUNS] [BIN_DIR]     # defaults: 20, target/release
#
# Needs jq. Outputs in a temporary folder, removed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-20}
bin=${2:-target/release}
horizon=400
[ -x "$bin/marlas" ] || { echo "crash-soak: no $bin/marlas (cargo build --release --workspace --bins)" >&2; exit 2; }
work=$(mktemp -d)
launcher=
cleanup() {
    [ -n "$launcher" ] && kill "$launcher" 2>/dev/null || true
    rm -rf "$work"
}
trap cleanup EXIT

# The pid of robot $2 of run $1 (the run name is unique to this script).
agent_pid() { pgrep -f -- "marlas-agent --id $2 --run $1 " | head -1 || true; }

good=0
for ((r = 0; r < runs; r++)); do
    RANDOM=$((1000 + r))
    robots=(0 1 2 3 4)
    for ((i = 4; i > 0; i--)); do # Fisher-Yates: the first three are the victims
        j=$((RANDOM % (i + 1)))
        t=${robots[i]}; robots[i]=${robots[j]}; robots[j]=$t
    done
    victims=("${robots[@]:0:3}")
    ticks=($((10 + RANDOM % 190)) $((10 + RANDOM % 190)) $((10 + RANDOM % 190)))
    kinds=(KILL KILL STOP)
    out="$work/run$r"
    name="soak-$$-$r"
    started=$(date +%s.%N)
    "$bin/marlas" run --agents 5 --horizon $horizon --name "$name" --out "$out" >/dev/null 2>"$work/err$r" &
    launcher=$!
    done_=(false false false)
    resume_pid=; resume_at=
    pids=(); hits=()
    while kill -0 "$launcher" 2>/dev/null; do
        logged=0
        [ -f "$out/ticks.jsonl" ] && logged=$(wc -l <"$out/ticks.jsonl")
        for k in 0 1 2; do # look each victim up once, as soon as it runs
            [ -n "${pids[k]:-}" ] || pids[k]=$(agent_pid "$name" "${victims[k]}")
        done
        for k in 0 1 2; do
            if [ -n "${pids[k]}" ] && ! ${done_[k]} && [ "$logged" -ge "${ticks[k]}" ]; then
                pid=${pids[k]}
                kill -"${kinds[k]}" "$pid" 2>/dev/null || echo "    robot ${victims[k]} (pid $pid) was gone already"
                done_[k]=true
                hits[k]="${victims[k]}:${kinds[k]}@$logged"
                if [ "${kinds[k]}" = STOP ]; then resume_pid=$pid; resume_at=$(($(date +%s) + 3)); fi
            fi
        done
        if [ -n "$resume_pid" ] && [ "$(date +%s)" -ge "$resume_at" ]; then
            kill -CONT "$resume_pid" 2>/dev/null || true
            resume_pid=
        fi
        sleep 0.002
    done
    code=0; wait "$launcher" || code=$?
    launcher=
    secs=$(echo "$(date +%s.%N) - $started" | bc)
    want=$(printf '%s\n' "${victims[@]}" | sort -n | jq -sc .)
    got=$(jq -c .failed_robots "$out/summary.json" 2>/dev/null || echo none)
    finished=$(jq .robots_finished "$out/summary.json" 2>/dev/null || echo none)
    complete=$(jq -r '"\(.completed) \(.ticks_done)"' "$out/runtime.json" 2>/dev/null || echo none)
    lost=$(jq -c '[.robots_lost[] | "\(.robot)@\(.tick):\(.cause)"]' "$out/runtime.json" 2>/dev/null || echo none)
    verdict=BAD
    if [ "$code" = 0 ] && [ "$got" = "$want" ] && [ "$finished" = 2 ] && [ "$complete" = "true $horizon" ]; then
        verdict=ok
        good=$((good + 1))
    fi
    printf 'run %2d: %s exit %s, %5.1f s, hit (robot:signal@tick) %s, failed %s, lost %s\n' \
        "$r" "$verdict" "$code" "$secs" "${hits[*]}" "$got" "$lost"
    [ "$verdict" = ok ] || sed 's/^/    /' "$work/err$r" | tail -5
done
echo "crash-soak: $good of $runs runs finished with exit 0 and a correct summary"

#!/usr/bin/env bash
# Attacks and faults at startup, measured (loopback only, every loop bounded): prints one table
# row per case with how many of its runs came out as they should.
#
#   scripts/attack-soak.sh [RUNS] [BIN_DIR]     # defaults: 3, target/release
#
# Cases:
#   load      marlas run --agents 100 --size 180x180 --horizon 20 beside two busy processes
#             (`yes > /dev/null`): good when it exits 0 with all 100 robots finished
#   flood     300 idle TCP connections held on the coordinator's port from launch
#             (scripts/idle-flood.py), marlas run --agents 5: good when all 5 finish
#   links     symbolic links planted in --out: good when the run is refused and no target changes
#   busyport  --port taken by another process: good when the launcher exits within 2 s of its
#             coordinator
#   bigspec   a 22 MB spec: good when refused within 2 s
#   peer      --agent-mode peer with credentials: good when refused
# Needs jq and python3. Outputs in a temporary folder, removed at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-3}
bin=${2:-target/release}
[ -x "$bin/marlas" ] || { echo "attack-soak: no $bin/marlas (cargo build --release --workspace --bins)" >&2; exit 2; }
work=$(mktemp -d)
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    rm -rf "$work"
}
trap cleanup EXIT

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }
now() { date +%s.%N; }
rows=()
row() { rows+=("$(printf '%-9s %3s/%-3s %s' "$1" "$2" "$3" "$4")"); echo "  $1: $2 of $3 ($4)"; }

# A finished run: exit 0 and every robot finished.
finished() { [ "$(jq .robots_finished "$1/summary.json" 2>/dev/null)" = "$2" ]; }

echo "load: N = 100, 180x180, H = 20, two busy processes"
yes >/dev/null & pids+=($!)
yes >/dev/null & pids+=($!)
good=0; times=()
for ((r = 0; r < runs; r++)); do
    t=$(now); code=0
    timeout 600 "$bin/marlas" run --agents 100 --size 180x180 --horizon 20 --seed "$r" --out "$work/load$r" \
        >/dev/null 2>"$work/load$r.err" || code=$?
    secs=$(echo "$(now) - $t" | bc); times+=("$secs")
    if [ "$code" = 0 ] && finished "$work/load$r" 100; then good=$((good + 1)); else
        echo "    run $r: exit $code: $(tail -2 "$work/load$r.err" | tr '\n' ' ')"; fi
done
kill "${pids[@]}" 2>/dev/null || true; pids=()
row load "$good" "$runs" "wall s: ${times[*]}"

echo "flood: 300 idle connections from launch, N = 5"
good=0; times=()
for ((r = 0; r < runs; r++)); do
    port=$(free_port)
    python3 scripts/idle-flood.py "$port" 300 120 >"$work/flood$r.py" & flood=$!; pids+=($flood)
    t=$(now); code=0
    timeout 120 "$bin/marlas" run --agents 5 --port "$port" --out "$work/flood$r" >/dev/null 2>"$work/flood$r.err" \
        || code=$?
    secs=$(echo "$(now) - $t" | bc); times+=("$secs")
    kill "$flood" 2>/dev/null || true; wait "$flood" 2>/dev/null || true; pids=()
    if [ "$code" = 0 ] && finished "$work/flood$r" 5; then good=$((good + 1)); else
        echo "    run $r: exit $code: $(tail -2 "$work/flood$r.err" | tr '\n' ' ')"; fi
done
row flood "$good" "$runs" "wall s: ${times[*]}"

echo "links: symbolic links planted in --out"
good=0
for ((r = 0; r < runs; r++)); do
    out="$work/links$r"; mkdir -p "$out" "$work/targets$r"
    for f in .marlas.lock .outputs ticks.jsonl summary.json runtime.json trajectories.csv run.png spec.toml; do
        echo mine >"$work/targets$r/$f"; ln -s "$work/targets$r/$f" "$out/$f"
    done
    code=0; "$bin/marlas" run --agents 2 --horizon 10 --out "$out" >/dev/null 2>"$work/links$r.err" || code=$?
    changed=$(grep -Lx mine "$work/targets$r"/* "$work/targets$r"/.[a-z]* 2>/dev/null | wc -l)
    if [ "$code" != 0 ] && [ "$changed" = 0 ] && grep -q "symbolic link" "$work/links$r.err"; then good=$((good + 1)); fi
done
row links "$good" "$runs" "targets changed: none expected"

echo "busyport: the coordinator cannot listen"
good=0; times=()
for ((r = 0; r < runs; r++)); do
    port=$(free_port)
    python3 -c 'import socket,sys,time; s=socket.socket(); s.bind(("127.0.0.1",int(sys.argv[1]))); s.listen(); time.sleep(60)' \
        "$port" & holder=$!; pids+=($holder)
    sleep 0.3
    t=$(now); code=0
    timeout 60 "$bin/marlas" run --agents 2 --horizon 10 --port "$port" --out "$work/busy$r" >/dev/null 2>/dev/null || code=$?
    secs=$(echo "$(now) - $t" | bc); times+=("$secs")
    kill "$holder" 2>/dev/null || true; pids=()
    if [ "$code" != 0 ] && [ "$(echo "$secs < 4" | bc)" = 1 ]; then good=$((good + 1)); fi
done
row busyport "$good" "$runs" "launcher wall s (coordinator start included): ${times[*]}"

echo "bigspec: a 22 MB spec"
python3 -c 'import sys; open(sys.argv[1],"w").write("# padding\n" * 2_200_000)' "$work/big.toml"
t=$(now); code=0; "$bin/marlas" sim --spec "$work/big.toml" --out "$work/big" >/dev/null 2>"$work/big.err" || code=$?
secs=$(echo "$(now) - $t" | bc)
ok=0; [ "$code" != 0 ] && grep -q "more than" "$work/big.err" && [ "$(echo "$secs < 2" | bc)" = 1 ] && ok=1
row bigspec "$ok" 1 "refused in $secs s"

echo "peer: --agent-mode peer with credentials"
code=0; "$bin/marlas" run --agents 3 --horizon 10 --agent-mode peer --out "$work/peer" >/dev/null 2>"$work/peer.err" || code=$?
ok=0; [ "$code" != 0 ] && grep -q "peer runs only without authentication" "$work/peer.err" && ok=1
row peer "$ok" 1 "refused"

echo
printf '%-9s %-7s %s\n' case good detail
printf '%s\n' "${rows[@]}"

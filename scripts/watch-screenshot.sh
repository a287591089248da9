#!/usr/bin/env bash
# The terminal capture of `marlas watch` in docs/img/watch.txt: a live `marlas run --agents 5`
# (robot 3 fails at tick 80) watched inside a detached 120x40 tmux session, captured with
# `tmux capture-pane -p` at the first frame whose header shows tick FROM or later (the run takes
# well under a second in release, so that may be its last frame, which stays on screen 3 s).
# Usage: scripts/watch-screenshot.sh [OUT]   (BIN=target/release, PORT=7990, FROM=100)
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${BIN:-target/release}
port=${PORT:-7990}
from=${FROM:-100}
dest=${1:-docs/img/watch.txt}
dir=$(mktemp -d)
session=marlas-watch-$$
name=demo-$$
cleanup() {
    tmux kill-session -t "$session" 2>/dev/null || true
    [ -n "${run_pid:-}" ] && kill "$run_pid" 2>/dev/null || true
    rm -rf "$dir"
}
trap cleanup EXIT
tmux new-session -d -s "$session" -x 120 -y 40
# The watcher starts as soon as the launcher has written its credentials, before the first tick.
creds="$dir/run/watch.credentials"
tmux send-keys -t "$session" "clear; for i in \$(seq 500); do [ -f $creds ] && break; sleep 0.01; done; \
$bin/marlas watch --run $name --connect tcp/127.0.0.1:$port --credentials $creds --linger-ms 3000" Enter
sleep 0.5
"$bin/marlas" run --agents 5 --fail 3@80 --name "$name" --port "$port" --out "$dir/run" >"$dir/run.log" 2>&1 &
run_pid=$!
for _ in $(seq 3000); do
    tmux capture-pane -p -t "$session" >"$dir/pane.txt"
    tick=$(sed -n 's/^tick \([0-9]*\)\/.*/\1/p' "$dir/pane.txt" | head -1)
    if [ -n "$tick" ] && [ "$tick" -ge "$from" ]; then
        mkdir -p "$(dirname "$dest")"
        cp "$dir/pane.txt" "$dest"
        echo "captured tick $tick into $dest"
        wait "$run_pid"
        exit 0
    fi
    sleep 0.002
done
echo "no frame of tick $from or later was captured (see $dir/run.log)" >&2
exit 1

#!/usr/bin/env bash
# Writes fresh credentials for one compose run of N robots into DIR (created, mode 0700; any
# old files there are replaced): `coordinator` holds every `user:password` line (its router
# checks each connection against them), `robot-<i>` only robot i's line. Every file is 0600;
# the compose file mounts each into its own service only (read-only) and passes
# `--credentials`, never a password on a command line.
#
#   scripts/docker-credentials.sh 5 out/compose-secrets
#   scripts/docker-credentials.sh 6 out/compose-secrets 3   # and routers 1, 2 (router-<k> files)
#
# With K routers (docker-compose.routers.yml), `router-<k>` holds router k's own line (it
# authenticates to its parent, router (k-1)/2), its robots' (i mod K = k) and its child routers';
# `coordinator` also holds the routers' lines (router 0 is the coordinator's).
# The containers must run as the files' owner (MARLAS_USER, as scripts/docker-run.sh sets it) or
# as root. Credentials are per run: write them again before each `up`.
set -euo pipefail
n=${1:-}
dir=${2:-}
k=${3:-1}
if ! [[ "$n" =~ ^[0-9]+$ ]] || [ "$n" -lt 1 ] || [ "$n" -gt 200 ] || [ -z "$dir" ] \
    || ! [[ "$k" =~ ^[0-9]+$ ]] || [ "$k" -lt 1 ] || [ "$k" -gt 64 ]; then
    echo "usage: $0 N DIR [K]   (1 <= N <= 200 robots, 1 <= K <= 64 routers)" >&2
    exit 2
fi
umask 077
mkdir -p "$dir"
chmod 700 "$dir"
rm -f "$dir"/coordinator "$dir"/robot-* "$dir"/router-*
password() { head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n'; }
tmp=$(mktemp "$dir/.coordinator.XXXXXX")
echo "launcher:$(password)" >>"$tmp"
declare -a router_lines=()
for ((r = 1; r < k; r++)); do
    router_lines[r]="router-$r:$(password)"
    echo "${router_lines[r]}" >>"$tmp"
    echo "${router_lines[r]}" >"$dir/.router-$r"
done
for ((i = 0; i < n; i++)); do
    line="robot-$i:$(password)"
    echo "$line" >>"$tmp"
    echo "$line" >"$dir/robot-$i"
    r=$((i % k))
    if [ "$r" -gt 0 ]; then echo "$line" >>"$dir/.router-$r"; fi
done
for ((r = 1; r < k; r++)); do
    parent=$(((r - 1) / 2))
    if [ "$parent" -gt 0 ]; then echo "${router_lines[r]}" >>"$dir/.router-$parent"; fi
done
for ((r = 1; r < k; r++)); do mv "$dir/.router-$r" "$dir/router-$r"; done
mv "$tmp" "$dir/coordinator"

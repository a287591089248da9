#!/usr/bin/env bash
# Writes fresh credentials for one compose run of N robots into DIR (created, mode 0700; any
# old files there are replaced): `coordinator` holds every `user:password` line (its router
# checks each connection against them), `robot-<i>` only robot i's line. Every file is 0600;
# the compose file mounts each into its own service only (read-only) and passes
# `--credentials`, never a password on a command line.
#
#   scripts/docker-credentials.sh 5 out/compose-secrets
#
# The containers must run as the files' owner (MARLAS_USER, as scripts/docker-run.sh sets it) or
# as root. Credentials are per run: write them again before each `up`.
set -euo pipefail
n=${1:-}
dir=${2:-}
if ! [[ "$n" =~ ^[0-9]+$ ]] || [ "$n" -lt 1 ] || [ "$n" -gt 200 ] || [ -z "$dir" ]; then
    echo "usage: $0 N DIR   (1 <= N <= 200 robots)" >&2
    exit 2
fi
umask 077
mkdir -p "$dir"
chmod 700 "$dir"
rm -f "$dir"/coordinator "$dir"/robot-*
password() { head -c 16 /dev/urandom | od -An -tx1 | tr -d ' \n'; }
tmp=$(mktemp "$dir/.coordinator.XXXXXX")
echo "launcher:$(password)" >>"$tmp"
for ((i = 0; i < n; i++)); do
    line="robot-$i:$(password)"
    echo "$line" >>"$tmp"
    echo "$line" >"$dir/robot-$i"
done
mv "$tmp" "$dir/coordinator"

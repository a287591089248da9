#!/usr/bin/env bash
# Runs one MARLAS episode as containers and exits with the coordinator's exit code, also when
# robots stop or die on the way (a plan's stop, `docker kill`, `docker network disconnect`):
# `up --abort-on-container-exit` would end the whole run at the first robot that exits.
#
#   scripts/docker-run.sh                        # docker-compose.yml: 5 robots
#   scripts/docker-run.sh -n 8                   # a generated file for 8 robots
#   MARLAS_FLAGS="--horizon 60" MARLAS_PLAN=docs/plans/comm-failure.toml scripts/docker-run.sh
#   MARLAS_SPEC=out/sim/spec.toml scripts/docker-run.sh   # any run spec, e.g. a sim's
#   scripts/docker-run.sh -p myrun --keep        # project name; leave the containers for a look
#
# Builds nothing: run scripts/docker-build.sh first. Outputs go to $MARLAS_OUT (out/compose).
set -euo pipefail
cd "$(dirname "$0")/.."

n=
project=marlas
keep=false
while [ $# -gt 0 ]; do
    case "$1" in
        -n) n=$2; shift ;;
        -p) project=$2; shift ;;
        --keep) keep=true ;;
        -h | --help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "docker-run: unknown argument '$1' (try --help)" >&2; exit 2 ;;
    esac
    shift
done

if docker compose version >/dev/null 2>&1; then
    compose=(docker compose)
elif command -v docker-compose >/dev/null; then
    compose=(docker-compose)
else
    echo "docker-run: neither 'docker compose' nor 'docker-compose' is installed" >&2
    exit 1
fi

file=docker-compose.yml
if [ -n "$n" ] && [ "$n" != 5 ]; then
    mkdir -p target/docker
    file=target/docker/compose-$n.yml
    scripts/docker-compose-gen.sh "$n" >"$file"
fi
# Relative paths in the file are relative to the repository, wherever the file is.
compose+=(-f "$file" -p "$project" --project-directory .)

export MARLAS_OUT=${MARLAS_OUT:-./out/compose}
export MARLAS_USER=${MARLAS_USER:-$(id -u):$(id -g)}
export MARLAS_SECRETS=${MARLAS_SECRETS:-./out/compose-secrets}
mkdir -p "$MARLAS_OUT"
# Fresh credentials for every run (the containers run as their owner, MARLAS_USER).
scripts/docker-credentials.sh "${n:-5}" "$MARLAS_SECRETS"

down() { "${compose[@]}" down -v --remove-orphans -t 2 >/dev/null 2>&1 || true; }
if ! $keep; then trap down EXIT; fi
trap 'exit 130' INT TERM

"${compose[@]}" up -d
coordinator=$("${compose[@]}" ps -q coordinator)
"${compose[@]}" logs -f --no-color &
logs=$!
code=$(docker wait "$coordinator")
# The other robots leave within a few seconds of the world's stop; give the logs a moment.
for c in $("${compose[@]}" ps -q); do timeout 10 docker wait "$c" >/dev/null 2>&1 || true; done
kill "$logs" 2>/dev/null || true
wait "$logs" 2>/dev/null || true
"${compose[@]}" ps
echo "docker-run: coordinator exited with $code; outputs in $MARLAS_OUT"
exit "$code"

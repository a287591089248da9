#!/usr/bin/env bash
# Builds the MARLAS container image without pulling anything: the four binaries (stripped),
# the shared libraries `ldd` lists for them and the dynamic loader are staged as a root
# filesystem in target/docker/rootfs/, and docker/Dockerfile (FROM scratch) copies it in.
#
#   scripts/docker-build.sh                      # cargo build (debug, as CI does), image marlas:dev
#   scripts/docker-build.sh --release            # from a release build instead
#   scripts/docker-build.sh --bin-dir DIR        # binaries already built in DIR: no cargo
#   scripts/docker-build.sh --tag marlas:x       # another tag (or MARLAS_IMAGE=marlas:x)
#
# Debug binaries are the default because CI builds them anyway (`cargo build --workspace
# --bins`); stripped they are about as small as release ones, and a run gives the same numbers.
set -euo pipefail
cd "$(dirname "$0")/.."

profile=debug
bin_dir=
tag=${MARLAS_IMAGE:-marlas:dev}
while [ $# -gt 0 ]; do
    case "$1" in
        --release) profile=release ;;
        --debug) profile=debug ;;
        --bin-dir) bin_dir=$2; shift ;;
        --tag) tag=$2; shift ;;
        -h | --help) sed -n '2,12p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "docker-build: unknown argument '$1' (try --help)" >&2; exit 2 ;;
    esac
    shift
done

bins=(marlas-coordinator marlas-agent marlas-router marlas)
started=$(date +%s%N)
source="$profile build"
if [ -n "$bin_dir" ]; then
    source="binaries of $bin_dir"
else
    if [ "$profile" = release ]; then
        cargo build --release --workspace --bins --quiet
    else
        cargo build --workspace --bins --quiet
    fi
    bin_dir=target/$profile
fi
for b in "${bins[@]}"; do
    [ -x "$bin_dir/$b" ] || { echo "docker-build: $bin_dir/$b is missing" >&2; exit 1; }
done

stage=target/docker
mkdir -p "$stage"
# One build at a time per checkout (the integration test and a user may both build).
if command -v flock >/dev/null; then
    exec 9>"$stage/.lock"
    flock 9
fi
root=$stage/rootfs
rm -rf "$root"
mkdir -p "$root/usr/local/bin" "$root/etc" "$root/tmp"
chmod 1777 "$root/tmp"

strip_to() { # strip_to SRC DST: without symbols and debug info (about 13 MB instead of 230 MB)
    if command -v strip >/dev/null && strip -o "$2" "$1" 2>/dev/null; then return; fi
    if command -v objcopy >/dev/null && objcopy --strip-debug "$1" "$2" 2>/dev/null; then return; fi
    echo "docker-build: neither strip nor objcopy worked; copying $1 unstripped" >&2
    cp "$1" "$2"
}

declare -A libs=()
for b in "${bins[@]}"; do
    strip_to "$bin_dir/$b" "$root/usr/local/bin/$b"
    out=$(ldd "$bin_dir/$b" 2>&1) || {
        # A static binary needs no libraries.
        if grep -q "not a dynamic executable" <<<"$out"; then continue; fi
        echo "docker-build: ldd $b: $out" >&2
        exit 1
    }
    if grep -q "not found" <<<"$out"; then
        echo "docker-build: $b links a library this machine lacks:" >&2
        echo "$out" >&2
        exit 1
    fi
    # Lines are `libc.so.6 => /lib/x86_64-linux-gnu/libc.so.6 (0x...)` or, for the loader,
    # `/lib64/ld-linux-x86-64.so.2 (0x...)`; the vDSO has no file.
    while read -r path; do
        libs[$path]=1
    done < <(awk '{ for (i = 1; i <= NF; i++) if ($i ~ /^\//) { print $i; break } }' <<<"$out")
done
for lib in "${!libs[@]}"; do
    mkdir -p "$root$(dirname "$lib")"
    cp -L "$lib" "$root$lib"
done
cp docker/nsswitch.conf "$root/etc/nsswitch.conf"
cp docker/Dockerfile "$stage/Dockerfile"

old=$(docker image inspect -f '{{.Id}}' "$tag" 2>/dev/null || true)
docker build --quiet --tag "$tag" "$stage" >/dev/null
new=$(docker image inspect -f '{{.Id}}' "$tag")
# A rebuild leaves the previous image untagged: remove it unless a container still uses it.
if [ -n "$old" ] && [ "$old" != "$new" ]; then
    docker rmi "$old" >/dev/null 2>&1 || true
fi
# The image must run: a missing library or loader shows here, not in the middle of a compose run.
docker run --rm --network none "$tag" marlas-agent --version >/dev/null

size=$(docker image inspect -f '{{.Size}}' "$tag")
elapsed=$((($(date +%s%N) - started) / 1000000))
printf 'docker-build: %s (%s, %d libraries) %s MB, built in %d.%03d s\n' "$tag" "$source" \
    "${#libs[@]}" "$(awk -v b="$size" 'BEGIN { printf "%.1f", b / 1e6 }')" \
    $((elapsed / 1000)) $((elapsed % 1000))

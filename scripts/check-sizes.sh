#!/usr/bin/env bash
# Size limits of the workspace's Rust sources: no .rs file over 600 lines and no function over
# 80 lines, tests included. A function's lines are counted from its `fn` line to the closing
# brace at the same indentation (a declaration without a body, or a function on one line, counts
# nothing). Prints every offender and exits 1 if there is one.
#
# Usage: scripts/check-sizes.sh [FILE_LIMIT [FN_LIMIT]]   (run from anywhere inside the repository)
set -euo pipefail

file_limit=${1:-600}
fn_limit=${2:-80}
cd "$(git rev-parse --show-toplevel)"

mapfile -t files < <(git ls-files -co --exclude-standard -- '*.rs')
[ "${#files[@]}" -gt 0 ] || { echo "check-sizes: no .rs files found" >&2; exit 2; }

awk -v file_limit="$file_limit" -v fn_limit="$fn_limit" '
function report_file(f, n) {
    if (n > file_limit) { printf "%s: %d lines (limit %d)\n", f, n, file_limit; bad = 1 }
}
FNR == 1 {
    if (NR > 1) report_file(prev, lines)
    prev = FILENAME; depth = 0
}
{ lines = FNR }
# A function item: optional visibility and qualifiers, then `fn name`.
match($0, /^[ \t]*((pub(\([^)]*\))?|const|async|unsafe|default|extern( "[^"]*")?)[ \t]+)*fn[ \t]+[A-Za-z_][A-Za-z0-9_]*/) {
    head = substr($0, RSTART, RLENGTH)
    indent = head; sub(/[^ \t].*/, "", indent)
    name = head; sub(/.*fn[ \t]+/, "", name)
    # One line (`fn f() -> u8 { 1 }`) or no body (`fn f(&self);`): nothing to count.
    if ($0 !~ /(\}|;)[ \t]*(\/\/.*)?$/) {
        depth++; ind[depth] = indent; start[depth] = FNR; fname[depth] = name
    }
    next
}
depth > 0 && $0 ~ ("^" ind[depth] "\\}") {
    n = FNR - start[depth] + 1
    if (n > fn_limit) {
        printf "%s:%d: fn %s: %d lines (limit %d)\n", FILENAME, start[depth], fname[depth], n, fn_limit
        bad = 1
    }
    depth--
}
# A declaration whose signature spans lines and ends without a body.
depth > 0 && FNR > start[depth] && $0 ~ ("^" ind[depth] "[^ \t}].*;[ \t]*$") && $0 !~ /\{/ && $0 ~ /\);[ \t]*$|>;[ \t]*$/ {
    depth--
}
END {
    if (NR > 0) report_file(prev, lines)
    exit bad
}
' "${files[@]}" || { echo "check-sizes: offenders above (files over $file_limit lines, functions over $fn_limit)"; exit 1; }

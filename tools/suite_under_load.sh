#!/usr/bin/env bash
# The default suite on a busy machine: once quiet, then 3 times in a row beside two CPU hogs.
#
#   tools/suite_under_load.sh [commit]      (default: HEAD of this checkout)
#
# Each of the four runs is `.ci/run` (the README's test command, CI=true) in a fresh clone of
# this repository at that commit, in a temp directory of its own (removed afterwards; the
# logs are kept).  Runs 2-4 have two `yes >/dev/null` processes beside them, started just
# before and killed just after each run (and by the trap, whatever ends the script).  The
# result is a markdown table on stdout, for docs/explanation/testing.md ("Holding on a busy
# machine"); the check is: every loaded run passes, each within 3x the quiet run's wall time.
#
# It takes the machine for 20-60 minutes: run it when nobody else needs the CPUs.
#
#   QUIET_WALL=<seconds> QUIET_FROM=<what> tools/suite_under_load.sh [commit]
#
# reuses a quiet run measured before (by this script, on a commit whose code is the same)
# instead of run 1; the table's first row then says where that figure comes from.
# Exit status: 0 if the check holds, 1 if not.
set -uo pipefail

SRC="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
COMMIT="$(git -C "$SRC" rev-parse --verify "${1:-HEAD}^{commit}")" || exit 2
WORK="$(mktemp -d "${TMPDIR:-/tmp}/suite_under_load.XXXXXX")"
LOGS="$WORK/logs"
mkdir -p "$LOGS"
HOGS=()

stop_hogs() {
    local pid
    for pid in "${HOGS[@]}"; do
        kill "$pid" 2>/dev/null
        wait "$pid" 2>/dev/null
    done
    HOGS=()
}

cleanup() {
    stop_hogs
    rm -rf "$WORK"/clone-*
}
trap cleanup EXIT
trap 'exit 130' INT TERM

say() { printf '[suite_under_load] %s\n' "$*" >&2; }

load1() { cut -d' ' -f1 /proc/loadavg; }

# $1 = run number, $2 = hogs (0 or 2).  Sets WALL, CODE, SUMMARY, LOAD_BEFORE, LOAD_AFTER.
one_run() {
    local n="$1" hogs="$2" clone="$WORK/clone-$1" log="$LOGS/run-$1.log" t0 t1 i
    git clone -q --no-checkout "$SRC" "$clone" && git -C "$clone" checkout -q "$COMMIT" || {
        say "clone of $COMMIT failed"; exit 2; }
    for ((i = 0; i < hogs; i++)); do
        yes >/dev/null &
        HOGS+=("$!")
    done
    LOAD_BEFORE="$(load1)"
    say "run $n ($hogs hogs, load $LOAD_BEFORE): $clone, log $log"
    t0="$(date +%s.%N)"
    (cd "$clone" && CI=true bash .ci/run) >"$log" 2>&1
    CODE=$?
    t1="$(date +%s.%N)"
    LOAD_AFTER="$(load1)"
    stop_hogs
    WALL="$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')"
    # pytest's last summary line, e.g. "= 690 passed, 2 warnings in 301.20s (0:05:01) ="
    SUMMARY="$(grep -E '^=+ .*(passed|failed|error).* in [0-9.]+s' "$log" | tail -1 \
        | sed -E 's/^=+ //; s/ =+$//')"
    [ -n "$SUMMARY" ] || SUMMARY="no pytest summary (exit $CODE; see the log)"
    rm -rf "$clone"
    say "run $n: exit $CODE in $WALL s: $SUMMARY"
}

CPU="$(lscpu | sed -n 's/^Model name: *//p' | head -1)"
NCPU="$(nproc)"
ROWS=()
ok=1
if [ -n "${QUIET_WALL:-}" ]; then
    QUIET="$QUIET_WALL"
    say "run 1 not repeated: quiet wall $QUIET s (${QUIET_FROM:-given})"
    ROWS+=("| 1 | quiet (${QUIET_FROM:-given}) | - | $QUIET s | 1.00 | - | - |")
else
    one_run 1 0
    QUIET="$WALL"
    [ "$CODE" -eq 0 ] || ok=0
    ROWS+=("| 1 | quiet | $LOAD_BEFORE / $LOAD_AFTER | $WALL s | 1.00 | $CODE | $SUMMARY |")
fi
for n in 2 3 4; do
    one_run "$n" 2
    ratio="$(awk -v a="$WALL" -v q="$QUIET" 'BEGIN { printf "%.2f", a / q }')"
    if [ "$CODE" -ne 0 ] || awk -v r="$ratio" 'BEGIN { exit !(r > 3.0) }'; then ok=0; fi
    ROWS+=("| $n | 2 x \`yes\` | $LOAD_BEFORE / $LOAD_AFTER | $WALL s | $ratio | $CODE | $SUMMARY |")
done

echo "Measured $(date -u '+%Y-%m-%d %H:%M UTC') by \`tools/suite_under_load.sh\` on commit" \
    "\`${COMMIT:0:12}\`, $NCPU CPUs (\`lscpu\`: \"$CPU\"); each run \`.ci/run\` in a fresh clone."
echo
echo '| run | beside it | load before / after | wall (.ci/run) | x quiet | exit | pytest |'
echo '|---|---|---|---|---|---|---|'
printf '%s\n' "${ROWS[@]}"
echo
if [ "$ok" -eq 1 ]; then
    echo "All three loaded runs passed, each within 3x the quiet wall time."
else
    echo "**The check failed**: a loaded run failed or took more than 3x the quiet wall time" \
        "(logs: $LOGS)."
fi
say "logs kept in $LOGS"
[ "$ok" -eq 1 ]

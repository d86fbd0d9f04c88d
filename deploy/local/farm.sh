#!/usr/bin/env bash
# A local dusk farm: one coordinator and N workers on this machine.
#
#   deploy/local/farm.sh [--data DIR] [--workers N] [--threads T] [--port P] [-- COMMAND ...]
#
# Starts the coordinator (data in DIR, default out/farm; a free loopback
# port unless --port), then N workers of T render threads each (default:
# 2 workers of 1 thread, i.e. this 2-core machine). With a COMMAND, runs it
# with DUSK_DATA=DIR exported (so `dusk` finds the address and the client
# token) and stops the farm when it ends, exiting with its status; without
# one, serves until Ctrl-C. Logs go to DIR/logs/. Only the processes this
# script started are stopped.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bin="${DUSK_BIN:-$here/target/release}"
data="$here/out/farm"
workers=2
threads=1
port=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --data) data="$2"; shift 2 ;;
        --workers) workers="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        --port) port="$2"; shift 2 ;;
        --) shift; break ;;
        -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
        *) echo "farm.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    esac
done

for b in dusk-coordinator dusk-worker; do
    if [[ ! -x "$bin/$b" ]]; then
        echo "farm.sh: $bin/$b is missing; run 'make build' first" >&2
        exit 1
    fi
done

mkdir -p "$data/logs"
rm -f "$data/address"
pids=()
stop() {
    local status=$?
    trap - EXIT INT TERM
    if [[ ${#pids[@]} -gt 0 ]]; then
        # Workers first (they finish or give back their task), then the
        # coordinator.
        for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
            kill -TERM "${pids[$i]}" 2>/dev/null || true
            wait "${pids[$i]}" 2>/dev/null || true
        done
    fi
    exit "$status"
}
trap stop EXIT
trap 'exit 130' INT TERM

"$bin/dusk-coordinator" --data "$data" --listen "127.0.0.1:$port" \
    >"$data/logs/coordinator.out" 2>"$data/logs/coordinator.log" &
pids+=($!)
for _ in $(seq 1 100); do
    [[ -s "$data/address" ]] && break
    if ! kill -0 "${pids[0]}" 2>/dev/null; then
        echo "farm.sh: the coordinator did not start:" >&2
        cat "$data/logs/coordinator.log" >&2
        exit 1
    fi
    sleep 0.1
done
address="$(cat "$data/address")"
echo "farm: coordinator at http://$address (data in $data, logs in $data/logs)" >&2

for i in $(seq 1 "$workers"); do
    "$bin/dusk-worker" --coordinator "http://$address" --token-file "$data/worker.token" \
        --threads "$threads" --name "local-$i" 2>"$data/logs/worker-$i.log" &
    pids+=($!)
done
echo "farm: $workers workers of $threads thread(s) each" >&2

export DUSK_DATA="$data"
if [[ $# -gt 0 ]]; then
    "$@"
else
    echo "farm: serving until Ctrl-C" >&2
    wait "${pids[0]}"
fi

#!/usr/bin/env bash
# A local dusk farm: one coordinator (or N replicas of one) and N workers on
# this machine.
#
#   deploy/local/farm.sh [--data DIR] [--workers N] [--threads T] [--port P]
#                        [--postgres] [--s3] [--replicas N] [-- COMMAND ...]
#
# Starts the coordinator (data in DIR, default out/farm; a free loopback
# port unless --port), then N workers of T render threads each (default:
# 2 workers of 1 thread, i.e. this 2-core machine). With a COMMAND, runs it
# with DUSK_DATA=DIR exported (so `dusk` finds the address and the client
# token) and stops the farm when it ends, exiting with its status; without
# one, serves until Ctrl-C. Logs go to DIR/logs/. Only the processes this
# script started are stopped.
#
# --postgres and --s3 start a PostgreSQL and an S3 server for the farm
# (deploy/local/services.py serve, data and logs in DIR/services; `make
# postgres tools` installs them) and put the coordinator's store and
# objects there. --replicas N (needs both) starts N coordinator replicas
# over them, replica i with its own data folder DIR/replica-i (port P+i-1
# with --port), all sharing the token files DIR/client.token and
# DIR/worker.token; worker i tries replica i first and the others after.
# The COMMAND then also gets DUSK_COORDINATOR=URL1,URL2,... (the client
# fails over between them). In both modes the farm's data persists in DIR.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bin="${DUSK_BIN:-$here/target/release}"
python="${PYTHON:-python3}"
data="$here/out/farm"
workers=2
threads=1
port=0
postgres=0
s3=0
replicas=1
while [[ $# -gt 0 ]]; do
    case "$1" in
        --data) data="$2"; shift 2 ;;
        --workers) workers="$2"; shift 2 ;;
        --threads) threads="$2"; shift 2 ;;
        --port) port="$2"; shift 2 ;;
        --postgres) postgres=1; shift ;;
        --s3) s3=1; shift ;;
        --replicas) replicas="$2"; shift 2 ;;
        --) shift; break ;;
        -h|--help) awk 'NR > 1 && !/^#/ { exit } NR > 1' "$0"; exit 0 ;;
        *) echo "farm.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    esac
done
if ! [[ "$replicas" =~ ^[1-9][0-9]*$ ]]; then
    echo "farm.sh: --replicas must be a positive number" >&2
    exit 2
fi
if [[ $replicas -gt 1 && ( $postgres -eq 0 || $s3 -eq 0 ) ]]; then
    echo "farm.sh: --replicas $replicas needs --postgres and --s3 (replicas share one database and one bucket)" >&2
    exit 2
fi
# The shared-services layout: replica folders, token files in DATA.
shared=$((postgres || s3 || replicas > 1))

for b in dusk-coordinator dusk-worker; do
    if [[ ! -x "$bin/$b" ]]; then
        echo "farm.sh: $bin/$b is missing; run 'make build' first" >&2
        exit 1
    fi
done

mkdir -p "$data/logs"
pids=()
stop() {
    local status=$?
    trap - EXIT INT TERM
    if [[ ${#pids[@]} -gt 0 ]]; then
        # Workers first (they finish or give back their task), then the
        # coordinators, then the services.
        for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
            kill -TERM "${pids[$i]}" 2>/dev/null || true
            wait "${pids[$i]}" 2>/dev/null || true
        done
    fi
    exit "$status"
}
trap stop EXIT
trap 'exit 130' INT TERM

# Waits until FILE is not empty, while PID runs (what: for messages).
await_file() {
    local file="$1" pid="$2" what="$3" log="$4" tries="$5"
    for _ in $(seq 1 "$tries"); do
        [[ -s "$file" ]] && return 0
        if ! kill -0 "$pid" 2>/dev/null; then
            echo "farm.sh: $what did not start:" >&2
            cat "$log" >&2
            exit 1
        fi
        sleep 0.1
    done
    echo "farm.sh: $what did not start in time; see $log" >&2
    exit 1
}

if [[ $shared -eq 0 ]]; then
    rm -f "$data/address"
    "$bin/dusk-coordinator" --data "$data" --listen "127.0.0.1:$port" \
        >"$data/logs/coordinator.out" 2>"$data/logs/coordinator.log" &
    pids+=($!)
    await_file "$data/address" "${pids[0]}" "the coordinator" "$data/logs/coordinator.log" 100
    address="$(cat "$data/address")"
    urls=("http://$address")
    coordinator_pids=("${pids[0]}")
    echo "farm: coordinator at http://$address (data in $data, logs in $data/logs)" >&2
    echo "farm: dashboard at http://$address/ (sign in with the client token in $data/client.token)" >&2
else
    # The services print KEY=VALUE lines once both are up, then serve
    # until SIGTERM.
    services=()
    [[ $postgres -eq 1 ]] && services+=(--postgres)
    [[ $s3 -eq 1 ]] && services+=(--s3)
    env_file="$data/logs/services.env"
    rm -f "$env_file"
    "$python" "$here/deploy/local/services.py" serve "${services[@]}" --root "$data/services" \
        >"$env_file" 2>"$data/logs/services.log" &
    services_pid=$!
    pids+=("$services_pid")
    # initdb on the first start takes a while.
    await_file "$env_file" "$services_pid" "the services" "$data/logs/services.log" 1200
    database=""
    s3_endpoint=""
    bucket=""
    coordinator_env=()
    while IFS='=' read -r key value; do
        case "$key" in
            DUSK_TEST_POSTGRES) database="$value" ;;
            DUSK_TEST_S3_ENDPOINT) s3_endpoint="$value" ;;
            DUSK_TEST_S3_BUCKET) bucket="$value" ;;
            AWS_ACCESS_KEY_ID|AWS_SECRET_ACCESS_KEY|AWS_REGION|AWS_DEFAULT_REGION)
                coordinator_env+=("$key=$value") ;;
        esac
    done <"$env_file"
    store_args=()
    if [[ $postgres -eq 1 ]]; then
        [[ -n "$database" ]] || { echo "farm.sh: the services printed no database URL" >&2; exit 1; }
        store_args+=(--database "$database")
        echo "farm: PostgreSQL at $database (data in $data/services)" >&2
    fi
    if [[ $s3 -eq 1 ]]; then
        [[ -n "$s3_endpoint" && -n "$bucket" ]] || { echo "farm.sh: the services printed no S3 endpoint" >&2; exit 1; }
        store_args+=(--objects "s3://$bucket/farm" --s3-endpoint "$s3_endpoint")
        echo "farm: S3 at $s3_endpoint, objects in s3://$bucket/farm" >&2
    fi

    urls=()
    coordinator_pids=()
    for i in $(seq 1 "$replicas"); do
        folder="$data/replica-$i"
        mkdir -p "$folder"
        rm -f "$folder/address"
        listen_port=0
        [[ $port -ne 0 ]] && listen_port=$((port + i - 1))
        # One at a time: the first creates the shared token files.
        env "${coordinator_env[@]}" "$bin/dusk-coordinator" --data "$folder" \
            --listen "127.0.0.1:$listen_port" --replica "replica-$i" \
            --client-token-file "$data/client.token" --worker-token-file "$data/worker.token" \
            "${store_args[@]}" \
            >"$data/logs/replica-$i.out" 2>"$data/logs/replica-$i.log" &
        pids+=($!)
        coordinator_pids+=($!)
        await_file "$folder/address" "$!" "replica $i" "$data/logs/replica-$i.log" 300
        address="$(cat "$folder/address")"
        urls+=("http://$address")
        echo "farm: replica-$i at http://$address (data in $folder, log $data/logs/replica-$i.log)" >&2
    done
fi

for i in $(seq 1 "$workers"); do
    # Worker i tries replica i first (round robin), then the others in turn.
    list=""
    for j in $(seq 0 $((${#urls[@]} - 1))); do
        list+="${list:+,}${urls[$(((i - 1 + j) % ${#urls[@]}))]}"
    done
    "$bin/dusk-worker" --coordinator "$list" --token-file "$data/worker.token" \
        --threads "$threads" --name "local-$i" 2>"$data/logs/worker-$i.log" &
    pids+=($!)
done
echo "farm: $workers workers of $threads thread(s) each" >&2

export DUSK_DATA="$data"
if [[ $shared -eq 1 ]]; then
    DUSK_COORDINATOR="$(IFS=,; echo "${urls[*]}")"
    export DUSK_COORDINATOR
fi
if [[ $# -gt 0 ]]; then
    "$@"
else
    if [[ $shared -eq 1 ]]; then
        echo "farm: for the client: export DUSK_DATA=$data DUSK_COORDINATOR=$DUSK_COORDINATOR" >&2
    fi
    echo "farm: serving until Ctrl-C" >&2
    if [[ $shared -eq 0 ]]; then
        wait "${coordinator_pids[0]}"
    else
        # Until a coordinator or the services stop.
        wait -n "${coordinator_pids[@]}" "$services_pid"
    fi
fi

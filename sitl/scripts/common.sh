# Shared by the run-beside scripts (source it): start the mavins daemon, start the autopilot,
# and stop every process they started (children, grandchildren and their process groups) when
# the script exits or gets SIGINT/SIGTERM.
#   MAVINS       daemon binary (default: mavins on PATH)
#   MAVINS_GCS   where the daemon sends its estimate (default udpout:127.0.0.1:14550)
#   MAVINS_ARGS  extra `mavins run` options, split on spaces (e.g. "--record flight.tlog")
#
# Every background command runs in its own process group (set -m), so a terminal's Ctrl-C
# reaches only this script, which then stops the children in order; nothing is left behind.

set -m
mavins="${MAVINS:-mavins}"
gcs="${MAVINS_GCS:-udpout:127.0.0.1:14550}"
read -ra mavins_args <<<"${MAVINS_ARGS:-}"
pids=()      # every background child, in start order
essential=() # the children whose exit ends the session (mavins, the autopilot)
names=()     # names[pid] for the messages
temp_dirs=() # removed by stop_all

# descendants PID: every process below PID (by parent PID), depth first.
descendants() {
    local c
    for c in $(ps -o pid= --ppid "$1" 2>/dev/null); do
        echo "$c"
        descendants "$c"
    done
}

# stop_all: SIGTERM to every child, its process group and every descendant (sim_vehicle.py's
# arducopter and MAVProxy run in sessions of their own), then SIGKILL what is left after 5 s.
stop_all() {
    local all=() p i
    for p in "${pids[@]}"; do
        all+=("$p")
        mapfile -t -O "${#all[@]}" all < <(descendants "$p")
    done
    for p in "${all[@]}"; do
        kill -TERM -- "-$p" 2>/dev/null || true
        kill -TERM "$p" 2>/dev/null || true
    done
    for ((i = 0; i < 50; i++)); do
        local alive=0
        for p in "${all[@]}"; do kill -0 "$p" 2>/dev/null && alive=1; done
        ((alive)) || break
        sleep 0.1
    done
    for p in "${all[@]}"; do
        kill -KILL -- "-$p" 2>/dev/null || true
        kill -KILL "$p" 2>/dev/null || true
    done
    wait 2>/dev/null || true
    for p in "${temp_dirs[@]}"; do rm -rf "$p"; done
}

on_exit() {
    local rc=$?
    trap - EXIT INT TERM
    stop_all
    exit "$rc"
}
on_signal() {
    trap - EXIT INT TERM
    echo "stopping (signal)" >&2
    stop_all
    exit 0
}
trap on_exit EXIT
trap on_signal INT TERM

# spawn NAME ESSENTIAL CMD...: CMD in the background, in its own process group.
spawn() {
    local name="$1" ess="$2"
    shift 2
    "$@" &
    pids+=($!)
    names[$!]="$name"
    [[ "$ess" == 1 ]] && essential+=($!)
    return 0
}

# alive_after SECONDS PID: fail (exit 1) if PID is gone after SECONDS.
alive_after() {
    sleep "$1"
    kill -0 "$2" 2>/dev/null || {
        echo "${names[$2]} (pid $2) failed to start" >&2
        exit 1
    }
}

# start_mavins PORT: `mavins run --autopilot udpin:0.0.0.0:PORT --gcs $gcs $MAVINS_ARGS`.
start_mavins() {
    command -v "$mavins" >/dev/null || { echo "mavins not found (set MAVINS=path/to/mavins)" >&2; exit 1; }
    spawn mavins 1 "$mavins" run --autopilot "udpin:0.0.0.0:$1" --gcs "$gcs" "${mavins_args[@]}"
    echo "mavins daemon pid ${pids[-1]}: udpin:0.0.0.0:$1 -> $gcs"
    alive_after 0.5 "${pids[-1]}"
}

# wait_session: until mavins or the autopilot exits (status 1: the session ended by itself) or a
# signal arrives (status 0, every child stopped).
wait_session() {
    local rc=0
    wait -n "${essential[@]}" || rc=$?
    local p
    for p in "${essential[@]}"; do
        kill -0 "$p" 2>/dev/null || echo "${names[$p]} (pid $p) exited (status $rc)" >&2
    done
    exit 1
}

# Shared by the run-beside scripts (source it): start the mavins daemon and stop every child
# process this script started, by PID, when it exits.
#   MAVINS      daemon binary (default: mavins on PATH)
#   MAVINS_GCS  where the daemon sends its estimate (default udpout:127.0.0.1:14550)

mavins="${MAVINS:-mavins}"
gcs="${MAVINS_GCS:-udpout:127.0.0.1:14550}"
pids=()

cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
}
trap cleanup EXIT INT TERM

# start_mavins PORT: `mavins run --autopilot udpin:0.0.0.0:PORT --gcs $gcs` in the background.
start_mavins() {
    command -v "$mavins" >/dev/null || { echo "mavins not found (set MAVINS=path/to/mavins)" >&2; exit 1; }
    "$mavins" run --autopilot "udpin:0.0.0.0:$1" --gcs "$gcs" &
    pids+=($!)
    echo "mavins daemon pid $!: udpin:0.0.0.0:$1 -> $gcs"
}

#!/usr/bin/env bash
# No ArduPilot, no PX4: run mavins beside the built-in simulated vehicle (mavins-sitl), which
# streams like ArduPilot SITL to UDP 14551 and answers SET_MESSAGE_INTERVAL.
#
#   sitl/scripts/builtin-sim.sh [mavins-sitl options, e.g. --scenario fig8 --gps-glitch 80,100,12,9]
#
# Environment: MAVINS (daemon binary), MAVINS_SITL (simulator binary), MAVINS_PORT (14551),
# MAVINS_GCS (udpout:127.0.0.1:14550). Both binaries come from `cargo build --release`.
set -euo pipefail

mavins="${MAVINS:-mavins}"
sim="${MAVINS_SITL:-mavins-sitl}"
port="${MAVINS_PORT:-14551}"
gcs="${MAVINS_GCS:-udpout:127.0.0.1:14550}"

pids=()
cleanup() {
    for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
    wait 2>/dev/null || true
}
trap cleanup EXIT INT TERM

"$mavins" run --autopilot "udpin:0.0.0.0:$port" --gcs "$gcs" &
pids+=($!)
sleep 1
"$sim" --udpout "127.0.0.1:$port" "$@" &
pids+=($!)
# The flight ends when the simulator does.
wait "${pids[1]}"

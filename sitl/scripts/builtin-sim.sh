#!/usr/bin/env bash
# No ArduPilot, no PX4: run mavins beside the built-in simulated vehicle (mavins-sitl), which
# streams like ArduPilot SITL to UDP 14551 and answers SET_MESSAGE_INTERVAL.
#
#   sitl/scripts/builtin-sim.sh [mavins-sitl options, e.g. --scenario fig8 --gps-glitch 80,100,12,9]
#
# Environment: MAVINS (daemon binary), MAVINS_SITL (simulator binary), MAVINS_PORT (14551),
# MAVINS_GCS (udpout:127.0.0.1:14550). Both binaries come from `cargo build --release`.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"

sim="${MAVINS_SITL:-mavins-sitl}"
port="${MAVINS_PORT:-14551}"

start_mavins "$port"
sleep 1
"$sim" --udpout "127.0.0.1:$port" "$@" &
pids+=($!)
# The flight ends when the simulator does.
wait "${pids[1]}"

#!/usr/bin/env bash
# Run the mavins daemon beside ArduPilot SITL (installed by the user; this script builds nothing).
#
#   sitl/scripts/ardupilot-sitl.sh                 # sim_vehicle.py -v ArduCopter (MAVProxy in between)
#   ARDUCOPTER_BIN=~/ardupilot/build/sitl/bin/arducopter ARDUPILOT_HOME=~/ardupilot \
#       sitl/scripts/ardupilot-sitl.sh             # the SITL binary alone, no MAVProxy
#   sitl/scripts/ardupilot-sitl.sh --noisy         # add the noisy-box sensor noise parameters
#
# Data path: ArduPilot --(UDP 14551)--> mavins run --(UDP 14550)--> your ground station.
# mavins asks ArduPilot for RAW_IMU at 200 Hz itself (SET_MESSAGE_INTERVAL); the parameter file
# sets SCHED_LOOP_RATE 400 and the SRx_* stream rates of the other messages.
# Environment: MAVINS (daemon binary, default `mavins`), MAVINS_PORT (14551), MAVINS_GCS
# (udpout:127.0.0.1:14550), VEHICLE (ArduCopter), HOME_LOC (CMAC: -35.363261,149.165237,584,353).
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"
params="$here/../params/ardupilot-mavins.parm"
noisy="$here/../params/ardupilot-noisy.parm"
port="${MAVINS_PORT:-14551}"
vehicle="${VEHICLE:-ArduCopter}"
home="${HOME_LOC:--35.363261,149.165237,584,353}"
param_files="$params"
if [[ "${1:-}" == "--noisy" ]]; then
    param_files="$params,$noisy"
fi

start_mavins "$port"

if [[ -n "${ARDUCOPTER_BIN:-}" ]]; then
    : "${ARDUPILOT_HOME:?set ARDUPILOT_HOME to the ardupilot checkout (for copter.parm)}"
    defaults="$ARDUPILOT_HOME/Tools/autotest/default_params/copter.parm,${param_files}"
    workdir="$(mktemp -d)"
    (cd "$workdir" && exec "$ARDUCOPTER_BIN" --model quad --speedup 1 -I0 --home "$home" \
        --defaults "$defaults" --serial1 "udpclient:127.0.0.1:$port") &
    pids+=($!)
    echo "arducopter pid ${pids[1]} in $workdir (console on tcp:127.0.0.1:5760)"
else
    command -v sim_vehicle.py >/dev/null || {
        echo "sim_vehicle.py not on PATH: add ardupilot/Tools/autotest or set ARDUCOPTER_BIN" >&2
        exit 1
    }
    add_params=()
    IFS=',' read -ra files <<<"$param_files"
    for f in "${files[@]}"; do add_params+=("--add-param-file=$f"); done
    # --streamrate=-1: MAVProxy must not override the SR0_* rates of the parameter file.
    sim_vehicle.py -v "$vehicle" --no-rebuild --custom-location="$home" \
        --out "udp:127.0.0.1:$port" "${add_params[@]}" --mavproxy-args="--streamrate=-1" &
    pids+=($!)
    echo "sim_vehicle.py pid ${pids[1]}"
fi

wait -n "${pids[@]}"

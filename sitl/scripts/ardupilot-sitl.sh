#!/usr/bin/env bash
# Run the mavins daemon beside ArduPilot SITL (installed by the user; this script builds nothing).
# Checked against ArduCopter 4.7 (MAVn_* stream-rate names) and 4.6 (SRn_* names).
#
#   sitl/scripts/ardupilot-sitl.sh                 # sim_vehicle.py -v ArduCopter (MAVProxy in between)
#   ARDUCOPTER_BIN=~/ardupilot/build/sitl/bin/arducopter ARDUPILOT_HOME=~/ardupilot \
#       sitl/scripts/ardupilot-sitl.sh             # the SITL binary alone, no MAVProxy
#   sitl/scripts/ardupilot-sitl.sh --noisy         # add the noisy-box sensor noise parameters
#
# Data path, sim_vehicle.py: arducopter SERIAL0 (tcp 5760) -> MAVProxy --(--out UDP 14551)-->
#   mavins run --(UDP 14550)--> your ground station. MAVProxy runs with --non-interactive (without
#   it, started from a script, it exits at once) and --streamrate=-1 (keep the file's rates).
# Data path, bare binary: arducopter SERIAL1 --(udpclient 14551)--> mavins run --> UDP 14550;
#   SERIAL0 is a TCP server on 5760 that does not wait for a connection (a ground station may
#   connect there to fly).
# mavins asks ArduPilot for RAW_IMU at 200 Hz itself (SET_MESSAGE_INTERVAL); the parameter file
# sets SCHED_LOOP_RATE 400 and the stream rates of the rest, SIM_STATE (truth) included.
# Ctrl-C / SIGTERM stops mavins, sim_vehicle.py, MAVProxy and arducopter. Exit status 1 when
# mavins or the autopilot fails to start or stops by itself.
# Environment: MAVINS (daemon binary, default `mavins`), MAVINS_PORT (14551), MAVINS_GCS
# (udpout:127.0.0.1:14550), MAVINS_ARGS (extra `mavins run` options), VEHICLE (ArduCopter),
# HOME_LOC (CMAC: -35.363261,149.165237,584,353), INSTANCE (-I, 0), SPEEDUP (1),
# SIM_VEHICLE (sim_vehicle.py command, default sim_vehicle.py on PATH), ARDUPILOT_WORKDIR (the bare
# binary's working directory, default a new temporary one).
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"
params="$here/../params/ardupilot-mavins.parm"
noisy="$here/../params/ardupilot-noisy.parm"
port="${MAVINS_PORT:-14551}"
vehicle="${VEHICLE:-ArduCopter}"
home="${HOME_LOC:--35.363261,149.165237,584,353}"
instance="${INSTANCE:-0}"
speedup="${SPEEDUP:-1}"
param_files="$params"
if [[ "${1:-}" == "--noisy" ]]; then
    param_files="$params,$noisy"
fi

start_mavins "$port"

if [[ -n "${ARDUCOPTER_BIN:-}" ]]; then
    defaults="$param_files"
    if [[ -n "${ARDUPILOT_HOME:-}" ]]; then
        defaults="$ARDUPILOT_HOME/Tools/autotest/default_params/copter.parm,$defaults"
    else
        echo "ARDUPILOT_HOME not set: starting without Tools/autotest/default_params/copter.parm" >&2
    fi
    # The working directory keeps eeprom.bin and the dataflash logs after the session.
    workdir="${ARDUPILOT_WORKDIR:-$(mktemp -d)}"
    mkdir -p "$workdir"
    # --serial0 tcp:0 (no ':wait'): arducopter starts without a ground station on tcp 5760.
    spawn arducopter 1 bash -c 'cd "$1" && shift && exec "$@"' _ "$workdir" \
        "$ARDUCOPTER_BIN" --model quad --speedup "$speedup" -I"$instance" --home "$home" \
        --defaults "$defaults" --serial0 "tcp:0" --serial1 "udpclient:127.0.0.1:$port"
    echo "arducopter pid ${pids[-1]} in $workdir (ground station: tcp:127.0.0.1:$((5760 + 10 * instance)))"
else
    sim_vehicle="${SIM_VEHICLE:-sim_vehicle.py}"
    command -v "$sim_vehicle" >/dev/null || {
        echo "sim_vehicle.py not on PATH: add ardupilot/Tools/autotest or set ARDUCOPTER_BIN" >&2
        exit 1
    }
    add_params=()
    IFS=',' read -ra files <<<"$param_files"
    for f in "${files[@]}"; do add_params+=("--add-param-file=$f"); done
    spawn sim_vehicle.py 1 "$sim_vehicle" -v "$vehicle" --no-rebuild -I"$instance" \
        --speedup "$speedup" --custom-location="$home" --out "udp:127.0.0.1:$port" \
        "${add_params[@]}" --mavproxy-args="--streamrate=-1 --non-interactive"
    echo "sim_vehicle.py pid ${pids[-1]}"
fi
alive_after 2 "${pids[-1]}"

wait_session

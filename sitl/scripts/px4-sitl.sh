#!/usr/bin/env bash
# Run the mavins daemon beside PX4 SITL with its built-in SIH simulator (no Gazebo). PX4 must
# already be built (`make px4_sitl` in PX4-Autopilot); this script builds nothing.
#
#   PX4_DIR=~/PX4-Autopilot sitl/scripts/px4-sitl.sh
#
# Data path: PX4's onboard (offboard API) link sends to UDP 14540 -> mavins run (udpin:0.0.0.0:14540)
# -> UDP 14550 (your ground station; PX4's own GCS link also sends there).
# HIGHRES_IMU reaches ~200 Hz only with IMU_INTEG_RATE = IMU_GYRO_RATEMAX = 400 (PX4 default ~123 Hz):
# they are exported as PX4_PARAM_* overrides for the boot and then checked over PX4's GCS link
# (udp 18570) with set-params.py, which sets them if missing (they then apply from the next start).
# Environment: MAVINS (daemon binary), MAVINS_PORT (14540), MAVINS_GCS (udpout:127.0.0.1:14550),
# PX4_DIR (~/PX4-Autopilot), PX4_SIM_MODEL (sihsim_quadx), PX4_SYS_AUTOSTART (10040).
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"
params="$here/../params/px4-mavins.params"
port="${MAVINS_PORT:-14540}"
px4_dir="${PX4_DIR:-$HOME/PX4-Autopilot}"
build="$px4_dir/build/px4_sitl_default"

[[ -x "$build/bin/px4" ]] || { echo "no $build/bin/px4: build PX4 first (make px4_sitl)" >&2; exit 1; }

# Parameter overrides read by PX4's POSIX startup script (rcS) at boot.
while read -r name value; do
    [[ -z "$name" || "$name" == \#* ]] && continue
    export "PX4_PARAM_${name}=${value}"
done <"$params"

start_mavins "$port"

(cd "$build/rootfs" && PX4_SYS_AUTOSTART="${PX4_SYS_AUTOSTART:-10040}" \
    PX4_SIM_MODEL="${PX4_SIM_MODEL:-sihsim_quadx}" exec "$build/bin/px4" -d) &
pids+=($!)
echo "px4 pid ${pids[1]} (SIH ${PX4_SIM_MODEL:-sihsim_quadx})"

sleep 10
python3 "$here/set-params.py" udpout:127.0.0.1:18570 "$params" ||
    echo "IMU rate parameters were not yet in effect: restart this script once" >&2

wait -n "${pids[@]}"

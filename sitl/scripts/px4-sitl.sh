#!/usr/bin/env bash
# Run the mavins daemon beside PX4 SITL with its built-in SIH simulator (no Gazebo). PX4 must
# already be built (`make px4_sitl` in PX4-Autopilot); this script builds nothing. Checked
# against PX4 v1.15 / v1.16 (airframe 10040_sihsim_quadx; MAVLink ports of instance 0 below).
#
#   PX4_DIR=~/PX4-Autopilot sitl/scripts/px4-sitl.sh
#
# PX4's MAVLink links in SITL (instance N adds N to each port):
#   GCS link      local udp 18570, sends to 14550 (QGroundControl listens there)
#   offboard API  local udp 14580, sends to 14540 -> mavins run (udpin:0.0.0.0:14540)
# mavins streams its estimate to MAVINS_GCS (UDP 14550, beside PX4's own GCS traffic).
# HIGHRES_IMU reaches ~200 Hz only with IMU_INTEG_RATE = IMU_GYRO_RATEMAX = 400 (PX4 default ~123 Hz):
# they are exported as PX4_PARAM_* overrides for the boot and then checked over PX4's GCS link
# with set-params.py, which sets them if missing (they then apply from the next start).
# Ctrl-C / SIGTERM stops mavins, px4 and the parameter check. Exit status 1 when mavins or px4
# fails to start or stops by itself.
# Environment: MAVINS (daemon binary), MAVINS_PORT (14540 + instance), MAVINS_GCS
# (udpout:127.0.0.1:14550), MAVINS_ARGS (extra `mavins run` options), PX4_DIR (~/PX4-Autopilot),
# PX4_BIN (the px4 binary, default $PX4_DIR/build/px4_sitl_default/bin/px4), PX4_INSTANCE (0),
# PX4_SYS_AUTOSTART (10040 = sihsim_quadx), PX4_PARAM_CHECK_DELAY (s before the check, 10).
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"
params="$here/../params/px4-mavins.params"
instance="${PX4_INSTANCE:-0}"
port="${MAVINS_PORT:-$((14540 + instance))}"
px4_gcs_port=$((18570 + instance))
px4_dir="${PX4_DIR:-$HOME/PX4-Autopilot}"
build="$px4_dir/build/px4_sitl_default"
px4_bin="${PX4_BIN:-$build/bin/px4}"
rootfs="$build/rootfs"

[[ -x "$px4_bin" ]] || { echo "no $px4_bin: build PX4 first (make px4_sitl) or set PX4_BIN" >&2; exit 1; }
if [[ ! -d "$rootfs" ]]; then
    # A px4 outside a build tree (PX4_BIN): run it in an empty directory, removed at the end.
    rootfs="$(mktemp -d)"
    temp_dirs+=("$rootfs")
fi

# Parameter overrides read by PX4's POSIX startup script (rcS) at boot.
while read -r name value; do
    [[ -z "$name" || "$name" == \#* ]] && continue
    export "PX4_PARAM_${name}=${value}"
done <"$params"

start_mavins "$port"

# PX4_SYS_AUTOSTART selects the airframe (10040_sihsim_quadx sets PX4_SIMULATOR=sihsim itself).
export PX4_SYS_AUTOSTART="${PX4_SYS_AUTOSTART:-10040}"
spawn px4 1 bash -c 'cd "$1" && shift && exec "$@"' _ "$rootfs" "$px4_bin" -d -i "$instance"
echo "px4 pid ${pids[-1]} in $rootfs (airframe $PX4_SYS_AUTOSTART, instance $instance)"
alive_after 2 "${pids[-1]}"

# The IMU-rate check runs beside the session (its failure only prints advice).
spawn set-params.py 0 bash -c 'sleep "$1" && python3 "$2" "udpout:127.0.0.1:$3" "$4" ||
    echo "IMU rate parameters were not yet in effect: restart this script once" >&2' \
    _ "${PX4_PARAM_CHECK_DELAY:-10}" "$here/set-params.py" "$px4_gcs_port" "$params"

wait_session

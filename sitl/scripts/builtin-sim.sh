#!/usr/bin/env bash
# No ArduPilot, no PX4: run mavins beside the built-in simulated vehicle (mavins-sitl), which
# streams like ArduPilot SITL to UDP 14551 and answers SET_MESSAGE_INTERVAL.
#
#   sitl/scripts/builtin-sim.sh [mavins-sitl options, e.g. --scenario fig8 --gps-glitch 80,100,12,9]
#
# The session ends when the simulated flight does (mavins then prints its summary, status 0);
# Ctrl-C / SIGTERM stops both earlier. Status 1 when either fails to start or mavins stops first.
# Environment: MAVINS (daemon binary), MAVINS_SITL (simulator binary), MAVINS_PORT (14551),
# MAVINS_GCS (udpout:127.0.0.1:14550), MAVINS_ARGS (extra `mavins run` options).
# Both binaries come from `cargo build --release`.
set -euo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
# shellcheck source=common.sh
source "$here/common.sh"

sim="${MAVINS_SITL:-mavins-sitl}"
port="${MAVINS_PORT:-14551}"
command -v "$sim" >/dev/null || { echo "mavins-sitl not found (set MAVINS_SITL=path/to/mavins-sitl)" >&2; exit 1; }

start_mavins "$port"
mavins_pid="${pids[-1]}"
spawn mavins-sitl 1 "$sim" --udpout "127.0.0.1:$port" "$@"
sim_pid="${pids[-1]}"
alive_after 0.5 "$sim_pid"

rc=0
wait -n "$mavins_pid" "$sim_pid" || rc=$?
if kill -0 "$sim_pid" 2>/dev/null; then
    echo "mavins (pid $mavins_pid) exited first (status $rc)" >&2
    exit 1
fi
((rc == 0)) || { echo "mavins-sitl exited with status $rc" >&2; exit 1; }
# The flight is over: let mavins print its summary, then stop.
kill -INT "$mavins_pid" 2>/dev/null || true
wait "$mavins_pid" || rc=$?
exit "$rc"

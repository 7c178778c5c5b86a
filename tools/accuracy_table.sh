#!/usr/bin/env bash
# Prints the accuracy table of docs/accuracy.md: `mavins replay` on every tlog in tests/data, mavins and the
# autopilot's own EKF from the same run, airborne samples (whole log for the static logs).
# Usage: tools/accuracy_table.sh [extra replay args, e.g. --filter reset]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/mavins
[ -n "${CARGO_TARGET_DIR:-}" ] && bin="$CARGO_TARGET_DIR/release/mavins"
echo "| flight | estimator | roll | pitch | yaw | horiz | vert | vel_h | vel_d | truth in 3σ pos / vel / att |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for f in box fig8 gpsglitch noisy-box px4-box static px4-static; do
  out=$("$bin" replay "tests/data/$f.tlog" "$@" 2>/dev/null)
  case $f in *static) which="whole log";; *) which="airborne";; esac
  cov=$(echo "$out" | sed -n 's/^truth within mavins 3-sigma (airborne): position \(.*\) %, velocity \(.*\) %, attitude \(.*\) %$/\1 \/ \2 \/ \3/p')
  [ "$which" = "whole log" ] && cov="—"
  for who in mavins autopilot; do
    row=$(echo "$out" | grep "^$who $which" | sed "s/^$who $which *//" | tr -s ' ' '|')
    label=$who; [ $who = autopilot ] && label="autopilot EKF"; c=$cov; [ $who = autopilot ] && c=""
    echo "| $f ($which) | $label |$row| $c |"
  done
done

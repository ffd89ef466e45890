#!/usr/bin/env bash
# Does a new subscriber disturb the running stack? Brings the stack up (ctr-bringup), waits
# 40 s, marks 90 s without joins (the control), then 30 times joins TOPIC (default
# /ctr/joint_command) with a new process that takes 50 samples and leaves, 3 s apart; stops.
# Compare the driver's WARN/ERROR lines in $OUT/join_stack.log with the marks in
# $OUT/join_marks.txt (wall-clock stamps, as in the ROS log lines). The bring-up files set
# FASTDDS_BUILTIN_TRANSPORTS=UDPv4 unless the caller set it; Fast DDS's default transports
# (shared memory and UDP), for comparison:
#   FASTDDS_BUILTIN_TRANSPORTS=DEFAULT TOPIC=/ctr/joint_states OUT=/tmp tools/join_experiment.sh
set -u
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT" && source env.sh >/dev/null 2>&1
ctr-bringup > ${OUT:-/tmp}/join_stack.log 2>&1 &
BR=$!
sleep 40
echo "control start $(date +%s.%N)" > ${OUT:-/tmp}/join_marks.txt
sleep 90
echo "joins start $(date +%s.%N)" >> ${OUT:-/tmp}/join_marks.txt
for i in $(seq 1 30); do python "$ROOT/tools/join_probe.py" ${TOPIC:-/ctr/joint_command} >> ${OUT:-/tmp}/join_marks.txt 2>&1; sleep 3; done
echo "joins end $(date +%s.%N)" >> ${OUT:-/tmp}/join_marks.txt
kill -INT $BR; wait $BR
echo done >> ${OUT:-/tmp}/join_marks.txt

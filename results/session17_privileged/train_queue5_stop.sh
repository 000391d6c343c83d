#!/bin/bash
# PROTOCOL.md 08:54: stop the linker16 training queue after DP-U3R palm (eval_queue5.sh then evaluates it)
cd /work/s17
until grep -q "done l16p_dpu3r_palm " logs/train_queue5.log; do sleep 5; done
pkill -f train_queue5.sh; pkill -f "job_name=l16p_dp3"
echo "$(date -u +%H:%M:%S) stopped"

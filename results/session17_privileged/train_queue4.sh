#!/bin/bash
# after train_queue3.sh (PROTOCOL.md addition 07:41): the training-seed replicates, tracked data, --seed=1001
while pgrep -f train_queue3.sh >/dev/null; do sleep 20; done
export SNAP=/work/s17/snap DATA=/work/s16/data_shadow_tracked REPO=local/telecatch_shadow_tracked
run() { local name=$1; shift; echo "$(date -u +%H:%M:%S) start $name"; /work/s17/train17.sh "$@" > /work/s17/logs/train_$name.log 2>&1; echo "$(date -u +%H:%M:%S) done $name rc=$?"; }
run t_dp3_palm_s1001 dp3 t_dp3_palm_s1001 --policy.cloud_frame=palm --seed=1001
run t_dpu3r_palm_s1001 dp_u3r t_dpu3r_palm_s1001 --policy.cloud_frame=palm --seed=1001

#!/bin/bash
# PROTOCOL.md addition 10:35, item 5: a third training (seed 1002) of each tracked ShadowHand backbone
until grep -q "done queue" /work/s18/logs/train_queue_none.log; do sleep 15; done
export SNAP=/work/s17/snap DATA=/work/s16/data_shadow_tracked REPO=local/telecatch_shadow_tracked
run() { local name=$1; shift; echo "$(date -u +%H:%M:%S) start $name"; /work/s18/train18.sh "$@" > /work/s18/logs/train_$name.log 2>&1; echo "$(date -u +%H:%M:%S) done $name rc=$?"; }
run t_dp_s1002 diffusion t_dp_s1002 --seed=1002
run t_dp3_s1002 dp3 t_dp3_s1002 --seed=1002
run t_dp3_palm_s1002 dp3 t_dp3_palm_s1002 --policy.cloud_frame=palm --seed=1002
run t_dpu3r_palm_s1002 dp_u3r t_dpu3r_palm_s1002 --policy.cloud_frame=palm --seed=1002
run t_dpu3r_world_s1002 dp_u3r t_dpu3r_world_s1002 --seed=1002
echo "$(date -u +%H:%M:%S) done queue"

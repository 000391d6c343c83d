#!/bin/bash
# session 17 training queue (PROTOCOL.md): the five privileged policies, then (if time) the tracked Chamfer palm
T=/work/main/results/session16_tracked/train.sh
export SNAP=/work/s17/snap
run() { local name=$1; shift; sed "s#/work/s16/runs#/work/s17/runs#" $T > /work/s17/train17.sh; chmod +x /work/s17/train17.sh
  echo "$(date -u +%H:%M:%S) start $name"; /work/s17/train17.sh "$@" > /work/s17/logs/train_$name.log 2>&1; echo "$(date -u +%H:%M:%S) done $name rc=$?"; }
export DATA=/work/s16/data_shadow_privileged REPO=local/telecatch_shadow
run p_dp diffusion p_dp
run p_dp3 dp3 p_dp3
run p_dpu3r_palm dp_u3r p_dpu3r_palm --policy.cloud_frame=palm
run p_dpu3r_world dp_u3r p_dpu3r_world
run p_dp3_palm dp3 p_dp3_palm --policy.cloud_frame=palm

#!/bin/bash
# the training lane (PROTOCOL.md rows 1-3, in order)
export SNAP=/work/s17/snap
run() { local name=$1; shift; echo "$(date -u +%H:%M:%S) start $name"; /work/s18/train18.sh "$@" > /work/s18/logs/train_$name.log 2>&1; echo "$(date -u +%H:%M:%S) done $name rc=$?"; }
# 1. linker16 privileged, the world-frame rows session 17 did not train
export DATA=/work/s17/data_linker16_privileged REPO=local/telecatch_linker16
run l16p_dp3 dp3 l16p_dp3
run l16p_dpu3r_world dp_u3r l16p_dpu3r_world
# 2. ShadowHand tracked, training seed 1001
export DATA=/work/s16/data_shadow_tracked REPO=local/telecatch_shadow_tracked
run t_dp_s1001 diffusion t_dp_s1001 --seed=1001
run t_dp3_s1001 dp3 t_dp3_s1001 --seed=1001
run t_dpu3r_world_s1001 dp_u3r t_dpu3r_world_s1001 --seed=1001
echo "$(date -u +%H:%M:%S) done queue"

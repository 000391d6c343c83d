#!/bin/bash
# linker16 privileged (PROTOCOL.md addition 08:36): the five policies by session 16's recipe
until [ -f /work/s17/logs/collect_l16.done ]; do sleep 15; done
export SNAP=/work/s17/snap DATA=/work/s17/data_linker16_privileged REPO=local/telecatch_linker16
run() { local name=$1; shift; echo "$(date -u +%H:%M:%S) start $name"; /work/s17/train17.sh "$@" > /work/s17/logs/train_$name.log 2>&1; echo "$(date -u +%H:%M:%S) done $name rc=$?"; }
run l16p_dp diffusion l16p_dp
run l16p_dp3_palm dp3 l16p_dp3_palm --policy.cloud_frame=palm
run l16p_dpu3r_palm dp_u3r l16p_dpu3r_palm --policy.cloud_frame=palm
run l16p_dp3 dp3 l16p_dp3
run l16p_dpu3r_world dp_u3r l16p_dpu3r_world

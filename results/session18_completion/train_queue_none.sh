#!/bin/bash
# PROTOCOL.md row 3 (if time allows): linker16 `none`, the five policies by session 16's recipe (seed 1000)
until [ -f /work/s18/logs/post.done ] && [ -f /work/s18/logs/collect_l16_none.done ]; do sleep 15; done
export SNAP=/work/s17/snap DATA=/work/s18/data_linker16_none REPO=local/telecatch_linker16_none
run() { local name=$1; shift; echo "$(date -u +%H:%M:%S) start $name"; /work/s18/train18.sh "$@" > /work/s18/logs/train_$name.log 2>&1; echo "$(date -u +%H:%M:%S) done $name rc=$?"; }
run l16n_dp diffusion l16n_dp
run l16n_dp3_palm dp3 l16n_dp3_palm --policy.cloud_frame=palm
run l16n_dpu3r_palm dp_u3r l16n_dpu3r_palm --policy.cloud_frame=palm
run l16n_dp3 dp3 l16n_dp3
run l16n_dpu3r_world dp_u3r l16n_dpu3r_world
echo "$(date -u +%H:%M:%S) done queue"

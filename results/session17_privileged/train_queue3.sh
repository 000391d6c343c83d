#!/bin/bash
# after train_queue.sh (PROTOCOL.md additions 06:58, 07:23): the tracked ablation, the five `none` policies, then the
# tracked Chamfer palm
export SNAP=/work/s17/snap
run() { local name=$1; shift; echo "$(date -u +%H:%M:%S) start $name"; /work/s17/train17.sh "$@" > /work/s17/logs/train_$name.log 2>&1; echo "$(date -u +%H:%M:%S) done $name rc=$?"; }
export DATA=/work/s16/data_shadow_tracked REPO=local/telecatch_shadow_tracked
run t_dpu3r_palm_norecon dp_u3r t_dpu3r_palm_norecon --policy.cloud_frame=palm --policy.lambda_recon=0
until [ -f /work/s17/logs/collect_none.done ]; do sleep 20; done
export DATA=/work/s17/data_shadow_none REPO=local/telecatch_shadow_none
run n_dp diffusion n_dp
run n_dp3 dp3 n_dp3
run n_dpu3r_palm dp_u3r n_dpu3r_palm --policy.cloud_frame=palm
run n_dpu3r_world dp_u3r n_dpu3r_world
run n_dp3_palm dp3 n_dp3_palm --policy.cloud_frame=palm
export DATA=/work/s16/data_shadow_tracked REPO=local/telecatch_shadow_tracked
run t_dpu3r_palm_chamfer dp_u3r_chamfer t_dpu3r_palm_chamfer --policy.cloud_frame=palm

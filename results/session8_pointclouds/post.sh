#!/bin/bash
# Table 2 (eval-mse) in the tracked setting, then the probes; run when the trainings are done
# (the privileged eval-mse ran as soon as its checkpoints existed: the same command on /work/s6/data_shadow
#  with [/work/s8/priv_dp/checkpoints/last/pretrained_model,/work/s8/priv_dp3/checkpoints/last/pretrained_model,dp_u3r_shadow])
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/s8/snap3:/work/s8/snap3/env_plugin
R=/work/main/results/session8_pointclouds
.venv/bin/telecatch eval-mse --policy_paths='[/work/s8/tr_dp/checkpoints/last/pretrained_model,/work/s8/tr_dp3/checkpoints/last/pretrained_model,/work/s8/tr_dpu3r_chamfer/checkpoints/last/pretrained_model]' \
  --dataset_root=/work/s8/data_shadow_tracked --dataset_repo_id=local/telecatch_shadow_tracked --out_dir=$R/mse/tracked > /work/s8/mse_tr.log 2>&1
.venv/bin/telecatch probe --policies='{DP-U3R per-point (privileged shipped): dp_u3r_shadow, DP-U3R Chamfer (tracked): /work/s8/tr_dpu3r_chamfer/checkpoints/last/pretrained_model, DP3 (privileged): /work/s8/priv_dp3/checkpoints/last/pretrained_model, DP3 (tracked): /work/s8/tr_dp3/checkpoints/last/pretrained_model}' \
  --dataset_root=/work/s6/data_shadow --dataset_repo_id=local/telecatch_shadow --out_dir=$R/probe > /work/s8/probe.log 2>&1
echo done

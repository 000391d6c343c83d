#!/bin/bash
# Table 2 and the probes (PROTOCOL.md), once the trainings are done: the privileged policies on the held-out
# privileged episodes 500-599; the tracked ablation / Chamfer policies beside session 16's DP-U3R palm on the
# held-out tracked episodes
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
R=/work/main/results/session17_privileged; C=checkpoints/last/pretrained_model; W=/work/s17/runs
T=/work/main/.venv/bin/telecatch
$T eval-mse --policy_paths="[$W/p_dp/$C,$W/p_dp3/$C,$W/p_dpu3r_world/$C,$W/p_dpu3r_palm/$C,$W/p_dp3_palm/$C]" \
  --dataset_root=/work/s16/data_shadow_privileged --dataset_repo_id=local/telecatch_shadow --seed=0 --out_dir=$R/mse
$T probe --policies="{DP3: $W/p_dp3/$C, DP-U3R: $W/p_dpu3r_world/$C, DP-U3R palm: $W/p_dpu3r_palm/$C, DP3 palm: $W/p_dp3_palm/$C}" \
  --dataset_root=/work/s16/data_shadow_privileged --dataset_repo_id=local/telecatch_shadow --out_dir=$R/probe

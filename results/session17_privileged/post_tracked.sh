#!/bin/bash
# the tracked ablation / Chamfer policies (PROTOCOL.md addition 06:58): Table 2 on the held-out tracked episodes
# and the probe, each beside session 16's DP-U3R palm in the same call
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
R=/work/main/results/session17_privileged; C=checkpoints/last/pretrained_model; W=/work/s17/runs
T=/work/main/.venv/bin/telecatch
$T eval-mse --policy_paths="[/work/s16/runs/dpu3r_palm/$C,$W/t_dpu3r_palm_norecon/$C,$W/t_dpu3r_palm_chamfer/$C]" \
  --dataset_root=/work/s16/data_shadow_tracked --dataset_repo_id=local/telecatch_shadow_tracked --seed=0 --out_dir=$R/mse_tracked
$T probe --policies="{DP-U3R palm: /work/s16/runs/dpu3r_palm/$C, DP-U3R palm no-recon: $W/t_dpu3r_palm_norecon/$C, DP-U3R palm Chamfer: $W/t_dpu3r_palm_chamfer/$C}" \
  --dataset_root=/work/s16/data_shadow_privileged --dataset_repo_id=local/telecatch_shadow --out_dir=$R/probe_tracked

#!/bin/bash
# Table 2 (eval-mse, tracked held-out episodes 500-599) and the probes (the privileged collection of the same
# seed: same episodes and clouds), once the five trainings are done (PROTOCOL.md)
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
R=/work/main/results/session16_tracked; C=checkpoints/last/pretrained_model; W=/work/s16/runs
T=/work/main/.venv/bin/telecatch
$T eval-mse --policy_paths="[$W/dp/$C,$W/dp3/$C,$W/dpu3r_world/$C,$W/dpu3r_palm/$C,$W/dp3_palm/$C]" \
  --dataset_root=/work/s16/data_shadow_tracked --dataset_repo_id=local/telecatch_shadow_tracked --seed=0 --out_dir=$R/mse
$T probe --policies="{DP3: $W/dp3/$C, DP-U3R: $W/dpu3r_world/$C, DP-U3R palm: $W/dpu3r_palm/$C, DP3 palm: $W/dp3_palm/$C}" \
  --dataset_root=/work/s16/data_shadow_privileged --dataset_repo_id=local/telecatch_shadow --out_dir=$R/probe
# addition (diagnostic): the same probe with only the palm-frame policies, so the random encoders are palm-frame
# copies (the first run's random rows re-initialise the world-frame encoders)
$T probe --policies="{DP-U3R palm: $W/dpu3r_palm/$C, DP3 palm: $W/dp3_palm/$C}" \
  --dataset_root=/work/s16/data_shadow_privileged --dataset_repo_id=local/telecatch_shadow --out_dir=$R/probe_palm_random

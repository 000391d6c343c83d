#!/bin/bash
# Table 2, linker16 privileged (PROTOCOL.md): the five policies on the held-out privileged episodes 500-599, run in
# the training lane after rows 1-2's trainings, before row 3's (train_queue_none.sh waits for post.done)
until grep -q "done queue" /work/s18/logs/train_queue.log; do sleep 15; done
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
C=checkpoints/last/pretrained_model
/work/main/.venv/bin/telecatch eval-mse \
  --policy_paths="[/work/s17/runs/l16p_dp/$C,/work/s18/runs/l16p_dp3/$C,/work/s18/runs/l16p_dpu3r_world/$C,/work/s17/runs/l16p_dpu3r_palm/$C,/work/s17/runs/l16p_dp3_palm/$C]" \
  --dataset_root=/work/s17/data_linker16_privileged --dataset_repo_id=local/telecatch_linker16 --seed=0 \
  --out_dir=/work/main/results/session18_completion/mse_l16_privileged
touch /work/s18/logs/post.done

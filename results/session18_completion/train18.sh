#!/bin/bash
# usage: train.sh <config name> <run name> [extra lerobot-train args...]   (session 18: PROTOCOL.md)
# the code snapshot of the run is on PYTHONPATH (SNAP); the data (DATA, REPO): the tracked Beta-expert collection
SNAP=${SNAP:-/work/s16/snapA}; DATA=${DATA:-/work/s16/data_shadow_tracked}; REPO=${REPO:-local/telecatch_shadow_tracked}
CFG=$1; RUN=$2; shift 2
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=$SNAP:$SNAP/env_plugin
EPS=$(python3 -c "print('[' + ','.join(map(str, range(500))) + ']')")
exec /work/main/.venv/bin/lerobot-train --config_path=$SNAP/lerobot_telecatch/configs/policies/$CFG.json \
  --dataset.repo_id=$REPO --dataset.root=$DATA --dataset.episodes="$EPS" \
  --output_dir=/work/s18/runs/$RUN --steps=2000 --save_freq=2000 --batch_size=32 --num_workers=2 --seed=1000 \
  --log_freq=100 --job_name=$RUN "$@"

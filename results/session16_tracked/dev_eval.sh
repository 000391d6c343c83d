#!/bin/bash
# PROTOCOL.md addition 05:31: development throws (--seed=500, 10 per training object), ShadowHand tracked
# usage: dev_eval.sh <out name> <policies dict>
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
exec /work/main/.venv/bin/telecatch eval-teleop --hand=shadow --objects='[train]' --trials=10 --seed=500 \
  --n_action_steps=1 --mixers='[]' --include_tele_pure=false --include_baselines=false --policies="$2" \
  --out=/work/s16/evals_dev/$1 --progress=true

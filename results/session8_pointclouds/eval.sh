#!/bin/bash
# usage: eval.sh <out name> <objects: train|unseen> <policies dict> <mixers list> <include tele-pure/baselines: true|false>
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/s8/snap3:/work/s8/snap3/env_plugin
.venv/bin/telecatch eval-teleop --hand=shadow --objects="[$2]" --trials=30 --seed=0 --operator=novice \
  --policies="$3" --mixers="$4" --n_action_steps=1 --include_tele_pure=$5 --include_baselines=$5 \
  --out=/work/s8/evals/$1 --progress=true

#!/bin/bash
# usage: [HAND=linker16] eval.sh <out name> <train|unseen> <policies dict> [extra eval-teleop args...]   (PROTOCOL.md rows)
OUT=$1; OBJ=$2; POL=$3; shift 3
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1
exec /work/main/.venv/bin/telecatch eval-teleop --hand=${HAND:-shadow} --objects="[$OBJ]" --trials=30 --seed=200 \
  --operator=novice --n_action_steps=1 --mixers='[]' --policies="$POL" --out=/work/s18/evals/$OUT --progress=true "$@"

#!/bin/bash
# linker16 rows of PROTOCOL.md (addition 04:44): five trainings in two lanes, then each policy's training-object
# row and the passive / Tele-Pure rows; evals under /work/s16/evals/l16/
R=/work/main/results/session16_tracked; export DATA=/work/s16/data_linker16_tracked REPO=local/telecatch_linker16_tracked HAND=linker16
C=checkpoints/last/pretrained_model; W=/work/s16/runs
lane() {  # lane <cfg> <run> <label> [extra train args]: train, then evaluate
  local cfg=$1 run=$2 label=$3; shift 3
  [ -f $W/$run/$C/model.safetensors ] || SNAP=/work/s16/snapB $R/train.sh $cfg $run "$@" > /work/s16/logs/train_$run.log 2>&1
  $R/eval.sh l16/${run}_train train "{$label: $W/$run/$C}" --include_tele_pure=false --include_baselines=false \
    > /work/s16/logs/eval_$run.log 2>&1
}
( lane diffusion l16_dp DP; lane dp_u3r l16_dpu3r_world DP-U3R; lane dp3 l16_dp3_palm "DP3 palm" --policy.cloud_frame=palm ) &
( lane dp3 l16_dp3 DP3; lane dp_u3r l16_dpu3r_palm "DP-U3R palm" --policy.cloud_frame=palm;
  $R/eval.sh l16/base_train train '{}' > /work/s16/logs/eval_l16_base.log 2>&1 ) &
wait
echo linker16 done

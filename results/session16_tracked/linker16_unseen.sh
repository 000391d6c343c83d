#!/bin/bash
# linker16 on the unseen objects (PROTOCOL.md addition 05:19), one lane; evals under /work/s16/evals/l16/
R=/work/main/results/session16_tracked; export HAND=linker16; C=checkpoints/last/pretrained_model; W=/work/s16/runs
for x in "l16_dp|DP" "l16_dp3|DP3" "l16_dpu3r_world|DP-U3R" "l16_dpu3r_palm|DP-U3R palm" "l16_dp3_palm|DP3 palm"; do
  run=${x%%|*}; label=${x#*|}
  $R/eval.sh l16/${run}_unseen unseen "{$label: $W/$run/$C}" --include_tele_pure=false --include_baselines=false \
    > /work/s16/logs/eval_${run}_unseen.log 2>&1
done
$R/eval.sh l16/base_unseen unseen '{}' > /work/s16/logs/eval_l16_base_unseen.log 2>&1
echo done

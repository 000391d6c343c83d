#!/bin/bash
# linker16 `none` rows (PROTOCOL.md row 3), after the evaluation lane's rows 1-2, as each training finishes
cd /work/s18
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin HAND=linker16
C=checkpoints/last/pretrained_model
until grep -q "done$" logs/eval_queue.log 2>/dev/null; do sleep 15; done
for pair in "l16n_dp:DP" "l16n_dp3_palm:DP3 palm" "l16n_dpu3r_palm:DP-U3R palm" "l16n_dp3:DP3" "l16n_dpu3r_world:DP-U3R"; do
  run=${pair%%:*}; label=${pair#*:}
  until grep -q "done $run " logs/train_queue_none.log; do sleep 15; done
  for obj in train unseen; do
    echo "$(date -u +%H:%M:%S) $run $obj"
    ./eval18.sh ${run}_$obj $obj "{$label: /work/s18/runs/$run/$C}" --include_tele_pure=false --include_baselines=false > logs/eval_${run}_$obj.log 2>&1
  done
done
echo "$(date -u +%H:%M:%S) done"

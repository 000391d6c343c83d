#!/bin/bash
# linker16 privileged rows on session 16's linker16 throws, as each training finishes (PROTOCOL.md addition 08:36)
cd /work/s17
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin HAND=linker16
C=checkpoints/last/pretrained_model
until [ -f /work/s17/logs/collect_l16.done ]; do sleep 15; done
for obj in train unseen; do echo "$(date -u +%H:%M:%S) base $obj"; ./eval17.sh l16p_base_$obj $obj '{}' > logs/eval_l16p_base_$obj.log 2>&1; done
for pair in "l16p_dp:DP" "l16p_dp3_palm:DP3 palm" "l16p_dpu3r_palm:DP-U3R palm" "l16p_dp3:DP3" "l16p_dpu3r_world:DP-U3R"; do
  run=${pair%%:*}; label=${pair#*:}
  until grep -q "done $run " logs/train_queue5.log; do sleep 15; done
  for obj in train unseen; do
    echo "$(date -u +%H:%M:%S) $run $obj"
    ./eval17.sh ${run}_$obj $obj "{$label: /work/s17/runs/$run/$C}" --include_tele_pure=false --include_baselines=false > logs/eval_${run}_$obj.log 2>&1
  done
done
echo "$(date -u +%H:%M:%S) done"

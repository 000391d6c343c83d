#!/bin/bash
# the evaluation lane: each policy's rows once its training is done (PROTOCOL.md rows 1-2)
cd /work/s18
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
C=checkpoints/last/pretrained_model
for item in "linker16:l16p_dp3:DP3" "linker16:l16p_dpu3r_world:DP-U3R" "shadow:t_dp_s1001:DP seed 1001" "shadow:t_dp3_s1001:DP3 seed 1001" "shadow:t_dpu3r_world_s1001:DP-U3R seed 1001"; do
  hand=${item%%:*}; rest=${item#*:}; run=${rest%%:*}; label=${rest#*:}
  until grep -q "done $run " logs/train_queue.log; do sleep 15; done
  for obj in train unseen; do
    echo "$(date -u +%H:%M:%S) $run $obj"
    HAND=$hand ./eval18.sh ${run}_$obj $obj "{$label: /work/s18/runs/$run/$C}" --include_tele_pure=false --include_baselines=false > logs/eval_${run}_$obj.log 2>&1
  done
done
echo "$(date -u +%H:%M:%S) done"

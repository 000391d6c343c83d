#!/bin/bash
# each privileged policy alone on the session-16 throws, as its training finishes (PROTOCOL.md)
cd /work/s17
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
C=checkpoints/last/pretrained_model
while pgrep -f eval_queue1.sh >/dev/null; do sleep 20; done
for pair in "p_dp:DP" "p_dp3:DP3" "p_dpu3r_palm:DP-U3R palm" "p_dpu3r_world:DP-U3R" "p_dp3_palm:DP3 palm"; do
  run=${pair%%:*}; label=${pair#*:}
  until grep -q "done $run " logs/train_queue.log; do sleep 20; done
  for obj in train unseen; do
    echo "$(date -u +%H:%M:%S) $run $obj"
    ./eval17.sh ${run}_$obj $obj "{$label: /work/s17/runs/$run/$C}" --include_tele_pure=false --include_baselines=false > logs/eval_${run}_$obj.log 2>&1
  done
done
echo "$(date -u +%H:%M:%S) done"

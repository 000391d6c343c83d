#!/bin/bash
# after eval_queue3.sh: each policy of train_queue4.sh on the session-16 throws as its training finishes
cd /work/s17
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
C=checkpoints/last/pretrained_model
while pgrep -f eval_queue3.sh >/dev/null; do sleep 20; done
for pair in "t_dp3_palm_s1001:DP3 palm seed 1001" "t_dpu3r_palm_s1001:DP-U3R palm seed 1001"; do
  run=${pair%%:*}; label=${pair#*:}
  until grep -q "done $run " logs/train_queue4.log; do sleep 20; done
  for obj in train unseen; do
    echo "$(date -u +%H:%M:%S) $run $obj"
    ./eval17.sh ${run}_$obj $obj "{$label: /work/s17/runs/$run/$C}" --include_tele_pure=false --include_baselines=false > logs/eval_${run}_$obj.log 2>&1
  done
done
echo "$(date -u +%H:%M:%S) done"

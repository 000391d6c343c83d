#!/bin/bash
# after eval_queue2.sh: each policy of train_queue3.sh on the session-16 throws as its training finishes
cd /work/s17
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
C=checkpoints/last/pretrained_model
while pgrep -f eval_queue2.sh >/dev/null; do sleep 20; done
for pair in "t_dpu3r_palm_norecon:DP-U3R palm no-recon" "n_dp:DP" "n_dp3:DP3" "n_dpu3r_palm:DP-U3R palm" "n_dpu3r_world:DP-U3R" "n_dp3_palm:DP3 palm" "t_dpu3r_palm_chamfer:DP-U3R palm Chamfer"; do
  run=${pair%%:*}; label=${pair#*:}
  until grep -q "done $run " logs/train_queue3.log; do sleep 20; done
  for obj in train unseen; do
    echo "$(date -u +%H:%M:%S) $run $obj"
    ./eval17.sh ${run}_$obj $obj "{$label: /work/s17/runs/$run/$C}" --include_tele_pure=false --include_baselines=false > logs/eval_${run}_$obj.log 2>&1
  done
done
echo "$(date -u +%H:%M:%S) done"

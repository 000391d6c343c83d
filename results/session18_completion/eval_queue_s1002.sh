#!/bin/bash
# PROTOCOL.md addition 10:35, item 5: the seed-1002 rows as each training finishes, after this lane's Tele-Catch rows
# usage: eval_queue_s1002.sh <Tele-Catch lane log> <run:label...>
cd /work/s18
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
C=checkpoints/last/pretrained_model
LANE=$1; shift
until grep -q "done$" $LANE 2>/dev/null; do sleep 15; done
for pair in "$@"; do
  run=${pair%%:*}; label=${pair#*:}
  until grep -q "done $run " logs/train_queue_s1002.log; do sleep 15; done
  for obj in train unseen; do
    echo "$(date -u +%H:%M:%S) $run $obj"
    ./eval18.sh ${run}_$obj $obj "{$label: /work/s18/runs/$run/$C}" --include_tele_pure=false --include_baselines=false > logs/eval_${run}_$obj.log 2>&1
  done
done
echo "$(date -u +%H:%M:%S) done"

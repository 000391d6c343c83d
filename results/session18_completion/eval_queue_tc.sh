#!/bin/bash
# PROTOCOL.md addition 10:35, item 4: Tele-Catch (daim, novice) per tracked backbone, after the linker16 none rows
# usage: eval_queue_tc.sh <pairs...>   (two lanes split the five policies)
cd /work/s18
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
C=checkpoints/last/pretrained_model
until grep -q "done$" logs/eval_queue_none.log 2>/dev/null; do sleep 15; done
for pair in "$@"; do
  run=${pair%%:*}; rest=${pair#*:}; path=${rest%%:*}; label=${rest#*:}
  echo "$(date -u +%H:%M:%S) $run"
  ./eval18.sh tc_${run}_train train "{$label: $path/$C}" --mixers='[daim]' --include_policy_only=false \
    --include_tele_pure=false --include_baselines=false > logs/eval_tc_${run}_train.log 2>&1
done
echo "$(date -u +%H:%M:%S) done"

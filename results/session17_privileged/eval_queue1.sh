#!/bin/bash
cd /work/s17
export PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
C=checkpoints/last/pretrained_model
echo "$(date -u +%H:%M:%S) repro"; ./eval17.sh repro_dpu3r_palm_ball ball "{DP-U3R palm: /work/s16/runs/dpu3r_palm/$C}" --include_tele_pure=false --include_baselines=false > logs/eval_repro.log 2>&1
echo "$(date -u +%H:%M:%S) base_train"; ./eval17.sh base_train train '{}' > logs/eval_base_train.log 2>&1
echo "$(date -u +%H:%M:%S) base_unseen"; ./eval17.sh base_unseen unseen '{}' > logs/eval_base_unseen.log 2>&1
echo "$(date -u +%H:%M:%S) done"

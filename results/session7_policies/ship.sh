#!/bin/bash
# Copy a lerobot-train checkpoint's pretrained_model folder into the package as a shipped policy.
#   results/session7_policies/ship.sh <run>/checkpoints/<step>/pretrained_model dp_u3r_<hand>
# The card (README.md) and evaluation files beside it are written by hand from results/session7_policies.
set -euo pipefail
SRC=$1; NAME=$2
DST="$(cd "$(dirname "$0")/../.." && pwd)/lerobot_telecatch/checkpoints/$NAME"
mkdir -p "$DST"
for f in config.json model.safetensors train_config.json policy_preprocessor.json policy_postprocessor.json \
         policy_preprocessor_step_4_normalizer_processor.safetensors \
         policy_postprocessor_step_0_unnormalizer_processor.safetensors; do
  cp "$SRC/$f" "$DST/$f"
done
du -sh "$DST"

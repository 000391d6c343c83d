#!/bin/bash
# PROTOCOL.md row 3's data, collected while the evaluation lane waits for its first policy
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 PYTHONPATH=/work/s17/snap:/work/s17/snap/env_plugin
/work/main/.venv/bin/telecatch collect --hand=linker16 --episodes_per_object=60 --workers=2 --seed=7 --object_state=none \
  --root=/work/s18/data_linker16_none --repo_id=local/telecatch_linker16_none && touch /work/s18/logs/collect_l16_none.done

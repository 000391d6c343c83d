#!/bin/bash
# A/B, interleaved: the CLI at HEAD (pq.read_table) and the working tree (parquet_read.read_table), N runs each
# of telecatch check-actions on the same dataset; counts runs that end other than with exit 0 / 1
D=/tmp/pytest-of-root/pytest-28/policy_dataset0/telecatch_policy_test; N=${1:-60}; a=0; b=0
cd /work/s16/verify
for i in $(seq 1 $N); do
  OMP_NUM_THREADS=1 PYTHONPATH=/work/s16/head:/work/s16/head/env_plugin /work/main/.venv/bin/python -m lerobot_telecatch.cli check-actions --root=$D >/dev/null 2>errA.txt; rc=$?
  if [ $rc -ne 0 ] && [ $rc -ne 1 ]; then a=$((a+1)); echo "HEAD run $i rc=$rc $(head -c 120 errA.txt)"; fi
  OMP_NUM_THREADS=1 /work/main/.venv/bin/python -m lerobot_telecatch.cli check-actions --root=$D >/dev/null 2>errB.txt; rc=$?
  if [ $rc -ne 0 ] && [ $rc -ne 1 ]; then b=$((b+1)); echo "fixed run $i rc=$rc $(head -c 120 errB.txt)"; fi
  echo "after $i: HEAD aborts $a, fixed aborts $b" > progress.txt
done
echo "HEAD (pq.read_table): $a aborts of $N; fixed (parquet_read): $b aborts of $N"

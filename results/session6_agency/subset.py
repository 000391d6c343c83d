"""Headline methods restricted to the secondary rows' seeds (trials 0-9 of each object, n = 100), from a run's
episodes.jsonl: the like-for-like comparison with the n = 100 rows.

    python results/session6_agency/subset.py /work/s6/eval/novice_headline/episodes.jsonl
"""
import collections
import json
import sys

from lerobot_telecatch.daim.agency import summarise
from lerobot_telecatch.stats import Rate

rows = [json.loads(line) for line in open(sys.argv[1])]
by = collections.defaultdict(list)
for r in rows:
    if r["seed"] % 1000 < 10:
        by[r["method"]].append(r)
for method, eps in by.items():
    a = summarise(eps)
    rate = Rate(sum(e["success"] for e in eps), len(eps))
    print(f"| {method} (seeds 0-9) | {len(eps)} | {rate.fmt()} | {a['ref_distance_flight']['mean']:.3f} | "
          f"{a['ref_distance_hold']['mean']:.3f} | {1000 * a['intent_error']['mean']:.1f} |")

"""Paired comparison of two methods on the same throws (exact two-sided McNemar test on discordant pairs).

    python paired.py evals/tracked_train_B/episodes.jsonl.gz "policy:DP-U3R" "Tele-Catch(DP-U3R)"

(an eval-teleop ``episodes.jsonl``, or gzipped)
"""
from __future__ import annotations

import gzip
import json
import math
import sys


def main(path: str, first: str, second: str) -> str:
    outcome: dict[str, dict] = {}
    for line in (gzip.open(path, "rt") if path.endswith(".gz") else open(path)):
        row = json.loads(line.replace("NaN", "null"))
        outcome.setdefault(row["method"], {})[(row["object"], row["seed"])] = row["success"]
    a, b = outcome[first], outcome[second]
    only_b = sum(b[k] and not a[k] for k in a)
    only_a = sum(a[k] and not b[k] for k in a)
    n, k = only_a + only_b, min(only_a, only_b)
    p = min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)
    return (f"{len(a)} paired throws: {second} caught {only_b} that {first} dropped, {first} caught {only_a} "
            f"that {second} dropped; exact McNemar p = {p:.4f}")


if __name__ == "__main__":
    print(main(*sys.argv[1:4]))

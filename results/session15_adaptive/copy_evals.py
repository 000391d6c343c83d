"""Copy the queue's eval-teleop run folders into results/session15_adaptive/evals: results.json, results.md and a
slim, gzipped episodes.jsonl (session 9's fields plus the adaptive mixer's `arm` and `judged_caught`).

    python results/session15_adaptive/copy_evals.py /work/s15/run/evals results/session15_adaptive/evals
"""
import gzip
import json
import shutil
import sys
from pathlib import Path

KEEP = ("method", "object", "seed", "success", "dropped", "ref_distance_flight", "ref_distance_hold", "intent_error",
        "arm", "judged_caught")

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
for run in sorted(p for p in src.iterdir() if (p / "results.json").exists()):
    out = dst / run.name
    out.mkdir(parents=True, exist_ok=True)
    for name in ("results.json", "results.md"):
        shutil.copy(run / name, out / name)
    rows = [json.loads(line.replace("NaN", "null")) for line in (run / "episodes.jsonl").read_text().splitlines()]
    slim = "".join(json.dumps({k: r[k] for k in KEEP if k in r}) + "\n" for r in rows)
    (out / "episodes.jsonl.gz").write_bytes(gzip.compress(slim.encode(), mtime=0))
    print(out, len(rows))

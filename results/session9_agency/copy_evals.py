"""Copy eval-teleop run folders into results/session9_agency/evals: results.json, results.md and a slim,
gzipped episodes.jsonl (the fields the paired tests and the agency means read).

    python results/session9_agency/copy_evals.py /work/s9/evals results/session9_agency/evals
"""
import gzip
import json
import shutil
import sys
from pathlib import Path

KEEP = ("method", "object", "seed", "success", "dropped", "ref_distance_flight", "ref_distance_hold", "intent_error")
RENAME = {"linker16_novice": "linker16-novice_headline", "linker16_expert": "linker16-expert_headline"}

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
for run in sorted(p for p in src.iterdir() if (p / "results.json").exists()):
    out = dst / RENAME.get(run.name, run.name)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("results.json", "results.md"):
        shutil.copy(run / name, out / name)
    rows = [json.loads(line.replace("NaN", "null")) for line in (run / "episodes.jsonl").read_text().splitlines()]
    slim = "".join(json.dumps({k: r.get(k) for k in KEEP}) + "\n" for r in rows)
    (out / "episodes.jsonl.gz").write_bytes(gzip.compress(slim.encode(), mtime=0))
    print(out, len(rows))

"""One of two queue workers: claims the next unclaimed job of jobs.txt (or argv[2]) (an O_EXCL marker file) and runs
`telecatch eval-teleop` with OMP_NUM_THREADS=1 (SEED=400 for the second throw set); logs to RUN/logs/<name>.log, outputs to RUN/evals/<name>."""
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).parent
SEED = os.environ.get("SEED", "300")  # PROTOCOL.md: 300 the headline, 400 the second throw set (section 6)
RUN = Path("/work/s19/run" if SEED == "300" else f"/work/s19/run{SEED}")  # claims, logs and eval outputs (the small result files are copied to ../evals after)
TC = "/work/main/.venv/bin/telecatch"
COMMON = ["--objects=[train]", "--trials=30", f"--seed={SEED}", "--intent=lift", "--n_action_steps=1", "--torch_threads=1"]
env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
(RUN / "claims").mkdir(exist_ok=True)
queue = RUN / "logs" / "queue.log"
JOBS = HERE / (sys.argv[2] if len(sys.argv) > 2 else "jobs.txt")
for line in JOBS.read_text().splitlines():
    if not line.strip() or line.startswith("#"):
        continue
    name, args = line.split("|", 1)
    try:
        os.close(os.open(RUN / "claims" / name, os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        continue
    argv = [TC, "eval-teleop", *COMMON] + ["--" + a.strip() for a in (" " + args).split(" --") if a.strip()]
    argv.append(f"--out={RUN / 'evals' / name}")
    with open(queue, "a") as q:
        q.write(f"{time.strftime('%H:%M:%S')} worker {sys.argv[1]} start {name}: {argv}\n")
    with open(RUN / "logs" / f"{name}.log", "w") as log:
        rc = subprocess.call(argv, stdout=log, stderr=subprocess.STDOUT, env=env)
    with open(queue, "a") as q:
        q.write(f"{time.strftime('%H:%M:%S')} worker {sys.argv[1]} end {name} rc={rc}\n")

"""`make bench`: run every benchmark script in bench/ in turn (their JSON lands in outputs/bench/).

The figures, with the command, machine and date of each, are recorded by hand in BENCHMARKS.md for now;
each script prints its own table. Run one with `python bench/<script>.py --help` for its options.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCRIPTS = [
    ["bench_env.py", "--seconds", "60", "--json", "outputs/bench/env.json"],
    ["bench_policies.py"],
    ["bench_input_pipeline.py", "--policy", "dp_u3r"],
    ["bench_daim.py"],
    ["bench_collect.py"],
]


def main() -> int:
    here = Path(__file__).resolve().parent
    Path("outputs/bench").mkdir(parents=True, exist_ok=True)
    failed = []
    for script, *args in SCRIPTS:
        print(f"\n=== {script} {' '.join(args)}", flush=True)
        if subprocess.call([sys.executable, str(here / script), *args]) != 0:
            failed.append(script)
    if failed:
        print(f"failed: {failed}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

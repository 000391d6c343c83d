"""`make bench`: run every benchmark script in bench/, keep each one's JSON in outputs/bench/<name>.json, and
rewrite the generated block of BENCHMARKS.md (between the bench:generated markers) from those files.

    python bench/run_all.py                         # every script, full settings (several minutes)
    python bench/run_all.py --only daim env         # a subset (the block still shows the others' last JSON)
    python bench/run_all.py --quick --no-write      # smoke test: tiny settings, BENCHMARKS.md untouched
    python bench/run_all.py --render-only           # re-render BENCHMARKS.md from outputs/bench/*.json

A script that fails is recorded as failed in its JSON (and in the block) and the others still run.
Everything outside the markers in BENCHMARKS.md is written by hand and kept byte for byte.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

from _common import REPO, command_line, utc_now
from render import render_block, replace_block

HERE = Path(__file__).resolve().parent


class Bench(NamedTuple):
    script: str
    args: list[str]  # the full run
    quick: list[str]  # a smoke test


BENCHES = {
    "env": Bench("bench_env.py", ["--seconds", "60"],
                 ["--seconds", "2", "--hands", "shadow", "--ratio-objects", "ball", "--cloud-objects", "ball",
                  "--block-steps", "30"]),
    "policies": Bench("bench_policies.py", [],
                      ["--rounds", "1", "--iters", "2", "--online-chunks", "2", "--train-steps", "1",
                       "--train-batch", "2"]),
    "input_pipeline": Bench("bench_input_pipeline.py", ["--policy", "dp_u3r"],
                            ["--policy", "dp_u3r", "--batch-size", "2", "--steps", "2", "--episodes", "4",
                             "--item-reads", "20"]),
    "daim": Bench("bench_daim.py", [], ["--reps", "3", "--sizes", "dp_u3r,tiny", "--hook-reps", "100"]),
    "collect": Bench("bench_collect.py", ["--checkpoint", "lerobot_telecatch/checkpoints/expert_shadow"],
                     ["--checkpoint", "lerobot_telecatch/checkpoints/expert_shadow", "--objects", "ball",
                      "--episodes_per_object", "2", "--episode_steps", "20"]),
}


def shown(path: Path) -> str:
    path = path.resolve()
    return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path)


def run_bench(name: str, out_dir: Path, quick: bool) -> bool:
    """Run one script (from the repo root) with ``--json out_dir/<name>.json``; record a failure there."""
    bench = BENCHES[name]
    path = out_dir / f"{name}.json"
    argv = [str(HERE / bench.script), *(bench.quick if quick else bench.args), "--json", shown(path)]
    print(f"\n=== {name}: {command_line(argv)}", flush=True)
    path.unlink(missing_ok=True)  # a failed run must not leave an older result looking current
    started = utc_now()
    returncode = subprocess.call([sys.executable, *argv], cwd=REPO)
    if returncode == 0 and path.exists():
        return True
    failed = f"exit status {returncode}" if returncode else "no JSON written"
    path.write_text(json.dumps({"script": bench.script, "command": command_line(argv), "failed": failed,
                                "started_utc": started, "finished_utc": utc_now(), "figures": []}, indent=2) + "\n")
    print(f"=== {name} failed: {failed}", flush=True)
    return False


def load_documents(out_dir: Path) -> dict[str, dict]:
    """{name: JSON document} of every bench with a file in ``out_dir``, in BENCHES order."""
    docs = {}
    for name in BENCHES:
        path = out_dir / f"{name}.json"
        if not path.exists():
            continue
        try:
            docs[name] = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            docs[name] = {"script": BENCHES[name].script, "failed": f"unreadable {path.name}: {err}"}
    return docs


def rewrite_benchmarks(path: Path, docs: dict[str, dict]) -> None:
    """Replace the generated block of ``path``; bytes outside the markers stay as they are."""
    text = path.read_bytes().decode("utf-8")
    path.write_bytes(replace_block(text, render_block(docs)).encode("utf-8"))
    print(f"rewrote the generated block of {shown(path)}")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="+", choices=list(BENCHES), metavar="NAME",
                    help=f"run only these ({', '.join(BENCHES)})")
    ap.add_argument("--quick", action="store_true", help="each script's small, fast settings (smoke test)")
    ap.add_argument("--no-write", action="store_true", help="leave BENCHMARKS.md untouched")
    ap.add_argument("--render-only", action="store_true", help="only re-render BENCHMARKS.md from the JSON files")
    ap.add_argument("--out-dir", type=Path, default=REPO / "outputs" / "bench")
    ap.add_argument("--benchmarks", type=Path, default=REPO / "BENCHMARKS.md", help="the file to rewrite")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    failed = []
    if not args.render_only:
        failed = [name for name in args.only or BENCHES if not run_bench(name, args.out_dir, args.quick)]
    if not args.no_write:
        rewrite_benchmarks(args.benchmarks, load_documents(args.out_dir))
    if failed:
        print(f"failed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

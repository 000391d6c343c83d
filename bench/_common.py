"""What every bench script shares: the machine it ran on, when and under what load, its figures (each
with a target) and the JSON file that ``bench/run_all.py`` turns into BENCHMARKS.md's generated block.

    bench_run = BenchRun()                # first thing in main(): start time (UTC) and load average
    ...
    bench_run.write(args.json, [Figure("daim_overhead_pct_tiny", "DAIM overhead", 1.2, "%", "<= 3")], results)
"""
from __future__ import annotations

import json
import math
import operator
import os
import platform
import shlex
import sys
import time
from dataclasses import asdict, dataclass
from importlib import metadata
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
COMPARISONS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt, "==": operator.eq}


@dataclass
class Figure:
    """One reported number. ``target`` is "<op> <number>" (e.g. ">= 0.7") or None; ``met`` follows from it."""

    name: str  # stable id, e.g. env_raw_ratio_shadow_ball
    label: str  # what a reader sees
    value: float | None
    unit: str = ""
    target: str | None = None
    met: bool | None = None

    def __post_init__(self) -> None:
        if self.value is not None and not math.isfinite(self.value):
            self.value = None
        if self.met is None and self.target is not None and self.value is not None:
            self.met = meets(self.value, self.target)


def meets(value: float, target: str) -> bool:
    op, number = target.split()
    return bool(COMPARISONS[op](value, float(number)))


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def ram_gb() -> float | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal:"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return None


def package_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def gpu_name() -> str | None:
    try:
        import torch
    except ImportError:
        return None
    return torch.cuda.get_device_name(0) if torch.cuda.is_available() else None


def machine() -> dict:
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "ram_gb": ram_gb(), "gpu": gpu_name(),
            "python": platform.python_version(), "torch": package_version("torch"),
            "mujoco": package_version("mujoco"), "lerobot": package_version("lerobot")}


def utc_now() -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime())


def command_line(argv: list[str]) -> str:
    """``python bench/<script>.py ARGS`` for ``argv`` = [script path, *args], the path relative to the repo."""
    script = Path(argv[0]).resolve()
    shown = script.relative_to(REPO) if script.is_relative_to(REPO) else script
    return shlex.join(["python", str(shown), *argv[1:]])


def add_json_option(parser, default: str | None = None, alias: str | None = None) -> None:
    """``--json PATH`` (and an older spelling of it, e.g. ``--out``)."""
    flags = ["--json"] + ([alias] if alias else [])
    parser.add_argument(*flags, dest="json", type=Path, default=default, metavar="PATH",
                        help="write the figures and raw results to this JSON file")


class BenchRun:
    """Created when a bench script starts; ``write`` records the run with its figures and raw results."""

    def __init__(self) -> None:
        self.started_utc = utc_now()
        self.load_avg_start = list(os.getloadavg())

    def document(self, figures: list[Figure], results: dict) -> dict:
        return {"script": Path(sys.argv[0]).name, "command": command_line(sys.argv), "machine": machine(),
                "started_utc": self.started_utc, "finished_utc": utc_now(),
                "load_avg_start": self.load_avg_start, "load_avg_end": list(os.getloadavg()),
                "figures": [asdict(f) for f in figures], "results": results}

    def write(self, path: Path | str | None, figures: list[Figure], results: dict) -> None:
        if path is None:
            return
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.document(figures, results), indent=2) + "\n")
        print(f"wrote {path}", file=sys.stderr)

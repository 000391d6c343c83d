"""BENCHMARKS.md's generated block (bench/render.py) and a smoke run of `make bench` (bench/run_all.py)."""
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", BENCH / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


render = load("render")
common = load("_common")

MACHINE = {"cpu": "Test CPU", "cores": 2, "ram_gb": 24.0, "gpu": None, "python": "3.12.1", "torch": "2.11.0",
           "mujoco": "4.0.1", "lerobot": "0.6.1"}
DOCS = {
    "env": {"command": "python bench/bench_env.py --seconds 2", "machine": MACHINE,
            "started_utc": "2026-12-13 21:00:00 UTC", "load_avg_start": [1.0, 1, 1], "load_avg_end": [1.5, 1, 1],
            "figures": [{"name": "env_raw_ratio_shadow_ball", "label": "env / raw, shadow ball", "value": 0.674,
                         "unit": "", "target": ">= 0.7", "met": False},
                        {"name": "env_cloud_ms_median", "label": "cloud per frame", "value": 1.179, "unit": "ms",
                         "target": "<= 1.5", "met": True}]},
    "daim": {"command": "python bench/bench_daim.py --reps 3", "machine": MACHINE,
             "started_utc": "2026-12-13 21:05:00 UTC", "load_avg_start": [2.0, 1, 1], "load_avg_end": [2.0, 1, 1],
             "figures": [{"name": "daim_hook_us_per_chunk", "label": "hook | alone", "value": 510.0, "unit": "us",
                          "target": None, "met": None}]},
    "collect": {"command": "python bench/bench_collect.py", "failed": "exit status 1", "figures": []},
    "policies": {"machine": "vm (x86_64), 2 CPUs", "latency_ms": {}},  # written before the scripts had figures
}
HAND_WRITTEN = ("# Benchmarks\n\nIntro line one,\nline two.\n\n## Targets at a glance\n\n"
                "| figure | measured |\n|---|---|\n| hand-written | 0.674 \n\nTrailing notes, no final newline")


def test_figure_met_follows_target():
    assert common.Figure("a", "a", 0.75, target=">= 0.7").met is True
    assert common.Figure("a", "a", 16.0, "ms", "<= 15").met is False
    assert common.Figure("a", "a", 1.0).met is None
    assert common.Figure("a", "a", float("nan"), target=">= 1").value is None


def test_block_has_machine_date_commands_and_figure_rows():
    block = render.render_block(DOCS)
    assert "Machine: Test CPU, 2 cores, 24 GB RAM, no GPU; python 3.12.1, torch 2.11.0" in block
    assert "Date: 2026-12-13 21:00:00 UTC to 2026-12-13 21:05:00 UTC." in block
    assert "| figure | target | measured | met | command |" in block
    assert "| env / raw, shadow ball | >= 0.7 | 0.674 | **no** | `python bench/bench_env.py --seconds 2` |" in block
    assert "| cloud per frame | <= 1.5 ms | 1.18 ms | yes | same |" in block
    assert "| hook \\| alone | - | 510 us | - | `python bench/bench_daim.py --reps 3` |" in block
    assert "| collect: **failed**: exit status 1 | - | - | - | `python bench/bench_collect.py` |" in block
    assert "| env | `python bench/bench_env.py --seconds 2` | 2026-12-13 21:00:00 UTC | 1.00 -> 1.50 | ok |" in block
    assert "| policies: no figures: JSON from an older version of the script | - | - | - | - |" in block
    assert block.count("Machine:") == 1


def test_block_without_runs_says_so():
    assert render.NO_RUN in render.render_block({})


def test_markers_inserted_after_intro_when_absent():
    out = render.replace_block(HAND_WRITTEN, "BLOCK\n")
    head, rest = out.split(render.BEGIN)
    assert head == "# Benchmarks\n\nIntro line one,\nline two.\n\n"
    assert rest.startswith("\nBLOCK\n" + render.END + "\n\n## Targets at a glance\n")
    assert out.replace(f"{render.BEGIN}\nBLOCK\n{render.END}\n\n", "") == HAND_WRITTEN


def test_rewrite_replaces_only_the_block():
    first = render.replace_block(HAND_WRITTEN, "old block\nwith lines\n")
    begin, end = first.index(render.BEGIN), first.index(render.END) + len(render.END)
    second = render.replace_block(first, render.render_block(DOCS))
    b2, e2 = second.index(render.BEGIN), second.index(render.END) + len(render.END)
    assert second[:b2] == first[:begin] and second[e2:] == first[end:]
    assert "old block" not in second and "env / raw, shadow ball" in second[b2:e2]
    assert render.replace_block(second, render.render_block(DOCS)) == second


def test_one_marker_only_is_an_error():
    with pytest.raises(ValueError):
        render.replace_block(HAND_WRITTEN + "\n" + render.END, "x")


@pytest.mark.slow
def test_run_all_quick_smoke(tmp_path):
    """`run_all.py --quick --only daim --no-write`: a JSON with figures, BENCHMARKS.md untouched."""
    before = (BENCH.parent / "BENCHMARKS.md").read_bytes()
    subprocess.run([sys.executable, str(BENCH / "run_all.py"), "--quick", "--only", "daim", "--no-write",
                    "--out-dir", str(tmp_path)], check=True, timeout=300)
    doc = json.loads((tmp_path / "daim.json").read_text())
    assert doc["figures"] and {"name", "label", "value", "unit", "target", "met"} <= set(doc["figures"][0])
    assert doc["machine"]["cores"] and doc["command"].startswith("python bench/bench_daim.py")
    assert "results" in doc and (BENCH.parent / "BENCHMARKS.md").read_bytes() == before

"""The package installs anywhere: both wheels built, installed non-editable into a clean target folder
(not the checkout), and used from a folder outside the checkout (issue 12's first "Done when" item).

The venv's interpreter provides the third-party dependencies; ``PYTHONPATH=<target>`` puts the wheels'
packages ahead of the venv's editable install (whose finder is appended to ``sys.meta_path``, after the
path finder), and every check asserts the code and metadata really come from the target.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "lerobot_telecatch"
SHIPPED_DIRS = ("configs", "templates", "checkpoints")   # read at run time, so they must be in the wheel
BUILD_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info", "build", "dist")

CHECK_SCRIPT = r'''
import json, subprocess, sys
from pathlib import Path

site, out, expect = Path(sys.argv[1]), Path(sys.argv[2]), json.loads(sys.argv[3])
# the tiny pipeline runs (the wheel's own console script) while this process checks the rest
pipeline = subprocess.Popen(expect["pipeline_cmd"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

import importlib.metadata as md
import lerobot_env_telecatch
import lerobot_telecatch
import draccus
from lerobot.configs.train import TrainPipelineConfig
from lerobot.configs.policies import PreTrainedConfig
from lerobot_telecatch.core.resources import config_names, config_path
from lerobot_telecatch.daim.synthetic_operator import load_profile
from lerobot_telecatch.expert.checkpoint import shipped_expert_dir
from lerobot_telecatch.expert.train import TrainRLConfig

report = {"files": {m.__name__: m.__file__ for m in (lerobot_telecatch, lerobot_env_telecatch)},
          "dists": {n: str(md.distribution(n).locate_file("")) for n in ("lerobot-telecatch", "lerobot_env_telecatch")},
          "extensions": lerobot_env_telecatch.EXTENSIONS,
          "known_policies": sorted(PreTrainedConfig.get_known_choices()),
          "names": {kind: config_names(kind) for kind in expect["names"]}}
report["profiles"] = {name: load_profile(name).to_dict() for name in ["ideal"] + config_names("operators")}
report["policies"] = {}
for name in config_names("policies"):
    path = config_path(f"configs/policies/{name}.json")
    cfg = draccus.parse(config_class=TrainPipelineConfig, config_path=str(path), args=["--dataset.repo_id=local/x"])
    report["policies"][name] = {"path": str(path), "type": cfg.policy.type, "horizon": cfg.policy.horizon}
report["expert_configs"] = {}
for name in config_names("expert"):
    path = config_path(f"configs/expert/{name}.json")
    report["expert_configs"][name] = draccus.parse(config_class=TrainRLConfig, config_path=str(path), args=[]).hand
report["expert_dir"] = str(shipped_expert_dir("shadow"))

stdout, stderr = pipeline.communicate(timeout=600)
report["pipeline"] = {"rc": pipeline.returncode, "stderr": stderr, "stdout_tail": stdout[-2000:]}
if pipeline.returncode == 0:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    state = json.loads((out / "pipeline_state.json").read_text())
    collected = state["stages"]["shadow/collect"]["outputs"]
    ds = LeRobotDataset(collected["repo_id"], root=collected["root"])
    frame = ds[len(ds) - 1]
    report["dataset"] = {"outputs": collected, "len": len(ds), "episodes": ds.num_episodes,
                         "cloud_shape": list(frame["observation.point_cloud"].shape),
                         "state_shape": list(frame["observation.state"].shape),
                         "env_state_shape": list(frame["observation.environment_state"].shape)}
print("REPORT=" + json.dumps(report))
'''


def _wheel_names(wheel: Path) -> set[str]:
    with zipfile.ZipFile(wheel) as zf:
        return set(zf.namelist())


def _shipped_files() -> set[str]:
    """The checkout's run-time files, as wheel member names (an independent list: the source tree)."""
    out = set()
    for folder in SHIPPED_DIRS:
        for path in (PACKAGE / folder).rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts:
                out.add(path.relative_to(REPO).as_posix())
    return out


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(wheels, site): both wheels built from a copy of the sources and installed with --target."""
    tmp = tmp_path_factory.mktemp("install")
    src = tmp / "src"   # a copy, so the build writes no egg-info / build/ into the checkout
    shutil.copytree(PACKAGE, src / "lerobot_telecatch", ignore=BUILD_IGNORE)
    shutil.copytree(REPO / "env_plugin", src / "env_plugin", ignore=BUILD_IGNORE)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, src / name)
    wheels, site = tmp / "wheels", tmp / "site"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(pip + ["wheel", "--no-deps", "--no-build-isolation", "--no-index", "-w", str(wheels),
                          str(src / "env_plugin"), str(src)], check=True, capture_output=True, timeout=300)
    subprocess.run(pip + ["install", "--no-deps", "--no-index", "--target", str(site), *map(str, wheels.glob("*.whl"))],
                   check=True, capture_output=True, timeout=300)
    return wheels, site


def test_wheels_ship_every_runtime_file(installed):
    wheels, _ = installed
    (main,) = wheels.glob("lerobot_telecatch-*.whl")
    (env,) = wheels.glob("lerobot_env_telecatch-*.whl")
    names = _wheel_names(main)
    expected = _shipped_files()
    assert {"lerobot_telecatch/configs/pipeline/demo.json", "lerobot_telecatch/configs/expert/README.md",
            "lerobot_telecatch/templates/telecatch_dataset_card.md.j2",
            "lerobot_telecatch/checkpoints/expert_shadow/expert.safetensors"} <= expected
    assert expected - names == set(), "run-time files missing from the wheel"
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    with zipfile.ZipFile(main) as zf:
        text = zf.read(entry_points).decode()
    assert "[lerobot_env_telecatch.extensions]" in text and "lerobot_telecatch.plugins" in text
    env_names = _wheel_names(env)
    env_source = {p.relative_to(REPO / "env_plugin").as_posix()
                  for p in (REPO / "env_plugin" / "lerobot_env_telecatch").rglob("*")
                  if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc"}
    assert {"lerobot_env_telecatch/catch_env.py", "lerobot_env_telecatch/hands/shadow.py"} <= env_source
    assert env_source - env_names == set(), "env files missing from the env wheel"
    assert not any(n.startswith("lerobot_telecatch/") for n in env_names)


def test_installed_wheels_work_outside_the_checkout(installed, tmp_path):
    _, site = installed
    out, elsewhere = tmp_path / "run", tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site), "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl",
           "HF_LEROBOT_HOME": str(tmp_path / "hf_lerobot")}
    telecatch = str(site / "bin" / "telecatch")   # the wheel's console script

    bad = subprocess.run([telecatch, "pipeline", "--preset=nope"], cwd=elsewhere, env=env, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode != 0 and "expected one of ['demo', 'paper']" in bad.stderr, bad.stderr

    pipeline_cmd = [telecatch, "pipeline", "--preset=demo", "--stop_after=collect", f"--out={out}",
                    "--collect.objects=[ball]", "--collect.episodes_per_object=2", "--collect.workers=1",
                    "--collect.object_state=tracked", "--progress=false"]
    expect = {"pipeline_cmd": pipeline_cmd, "names": ["expert", "operators", "pipeline", "policies"]}
    run = subprocess.run([sys.executable, "-c", CHECK_SCRIPT, str(site), str(out), json.dumps(expect)], cwd=elsewhere,
                         env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-4000:]
    report = json.loads(run.stdout.split("REPORT=", 1)[1])

    for module, where in [*report["files"].items(), *report["dists"].items()]:
        assert Path(where).resolve().is_relative_to(site.resolve()), f"{module} came from {where}, not the target"
    assert report["extensions"] == ["lerobot_telecatch.plugins"]
    assert {"dp_u3r", "dp3"} <= set(report["known_policies"])

    source = {kind: sorted(p.stem for p in (PACKAGE / "configs" / kind).glob("*.json")) for kind in expect["names"]}
    assert report["names"] == source and source["pipeline"] == ["demo", "paper"]
    for name in source["operators"]:
        fields = json.loads((PACKAGE / "configs" / "operators" / f"{name}.json").read_text())
        fields = {k: v for k, v in fields.items() if k not in ("description", "seed")}  # not profile fields
        assert {k: report["profiles"][name][k] for k in fields} == fields
    for name, policy in report["policies"].items():
        assert Path(policy["path"]).resolve().is_relative_to(site.resolve())
        shipped = json.loads((PACKAGE / "configs" / "policies" / f"{name}.json").read_text())["policy"]
        assert (policy["type"], policy["horizon"]) == (shipped["type"], shipped["horizon"])
    assert report["expert_configs"] == {name: json.loads((PACKAGE / "configs" / "expert" / f"{name}.json")
                                                         .read_text())["hand"] for name in source["expert"]}
    assert Path(report["expert_dir"]).resolve().is_relative_to(site.resolve())

    pipeline = report["pipeline"]
    assert pipeline["rc"] == 0, pipeline["stderr"][-4000:]
    assert "Traceback" not in pipeline["stderr"] and "libtorchcodec" not in pipeline["stderr"], pipeline["stderr"]
    dataset = report["dataset"]
    assert dataset["episodes"] == dataset["outputs"]["episodes"] == 2
    assert dataset["len"] == dataset["outputs"]["frames"] > 0
    assert dataset["cloud_shape"][1] == 3 and len(dataset["state_shape"]) == 1
    assert dataset["env_state_shape"] == [24]  # --collect.object_state=tracked reached the collector
    assert Path(dataset["outputs"]["root"]).resolve().is_relative_to(out.resolve())
    assert not list(elsewhere.iterdir()), "the run wrote into the working directory"


def test_env_package_imports_nothing_from_the_main_package():
    import ast

    offenders = []
    for path in (REPO / "env_plugin" / "lerobot_env_telecatch").rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) and not node.level else [])
            offenders += [f"{path.name}: {n}" for n in names if n.split(".")[0] == "lerobot_telecatch"]
            if isinstance(node, ast.Constant) and node.value in ("lerobot_telecatch", "lerobot_telecatch.plugins"):
                offenders.append(f"{path.name}: string {node.value!r}")
    assert offenders == []


def test_extensions_come_from_entry_points_and_a_failing_one_is_logged(tmp_path, monkeypatch, caplog):
    """``load_extensions`` imports what an entry-point group declares (here a fake distribution with one
    working and one broken extension) and logs, not raises, the broken one; the installed group is the
    main package's ``lerobot_telecatch.plugins``."""
    import importlib.metadata as md

    import lerobot_env_telecatch

    group = "telecatch_test.extensions"
    dist = tmp_path / "fake_ext-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-ext\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(f"[{group}]\ngood = fake_ext_good\nbroken = fake_ext_missing_module\n")
    (tmp_path / "fake_ext_good.py").write_text("LOADED = True\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with caplog.at_level(logging.ERROR, logger="lerobot_env_telecatch"):
        loaded = lerobot_env_telecatch.load_extensions(group)
    assert loaded == ["fake_ext_good"]
    assert sys.modules["fake_ext_good"].LOADED
    errors = [r.getMessage() for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "fake_ext_missing_module" in errors[0] and group in errors[0]
    declared = [e.value for e in md.entry_points(group=lerobot_env_telecatch.EXTENSIONS_GROUP)]
    assert declared == ["lerobot_telecatch.plugins"] and lerobot_env_telecatch.EXTENSIONS == declared


def test_config_lookup_prefers_an_existing_path_then_the_shipped_file(tmp_path, monkeypatch):
    from lerobot_telecatch.cli import expand_preset, resolve_config_path
    from lerobot_telecatch.core.resources import config_names, config_path

    shipped = PACKAGE / "configs" / "pipeline" / "demo.json"
    monkeypatch.chdir(tmp_path)   # no configs/ here: the shipped files
    assert config_path("configs/pipeline/demo.json").resolve() == shipped.resolve()
    assert config_path("pipeline/demo.json").resolve() == shipped.resolve()
    assert expand_preset("pipeline", ["--preset=demo"]) == [f"--config_path={config_path('pipeline/demo.json')}",
                                                             "--preset=demo"]
    assert resolve_config_path(["--config_path=configs/expert/shadow.json"]) == [
        f"--config_path={(PACKAGE / 'configs/expert/shadow.json').resolve()}"]
    assert config_names("operators") == sorted(p.stem for p in (PACKAGE / "configs/operators").glob("*.json"))
    with pytest.raises(ValueError, match="config kind 'preset'; expected one of"):
        config_names("preset")
    copy = tmp_path / "configs" / "pipeline" / "demo.json"   # a working-directory copy wins
    copy.parent.mkdir(parents=True)
    copy.write_text(shipped.read_text())
    assert config_path("configs/pipeline/demo.json") == copy
    assert resolve_config_path(["--config_path=configs/expert/shadow.json"])[0].endswith(
        "lerobot_telecatch/configs/expert/shadow.json")

"""Every ``telecatch <command> --help`` prints its fields, and no working command of ours (nor LeRobot's
CLIs with our plugin installed) prints a traceback: issue 12 (a bare ``%`` in a field comment crashed
argparse; LeRobot's torchcodec probe printed ~120 lines where torchcodec cannot load)."""
from __future__ import annotations

import dataclasses
import logging
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_telecatch import cli
from lerobot_telecatch.core.video_backend import VIDEO_BACKEND, quiet_torchcodec_fallback

BIN = Path(sys.executable).parent
NOISE = ("Traceback", "libtorchcodec")


def _env(**extra) -> dict:
    return {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl", **extra}


def _field_names(config_path: str) -> list[str]:
    return [f.name for f in dataclasses.fields(cli._load(config_path))]


def _names_all(text: str, names: list[str]) -> list[str]:
    """The field names that ``text`` does not show as ``--<name>`` (nested ones show as ``--<name>.x``)."""
    return [n for n in names if not re.search(rf"--{re.escape(n)}(?![\w])", text)]


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_every_command_help_prints_its_fields(name, capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main([name, "--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    assert f"usage: telecatch {name}" in text
    names = _field_names(cli.COMMANDS[name].config)
    assert names and _names_all(text, names) == []


def test_help_through_the_installed_console_script(tmp_path):
    """The real ``telecatch`` script: the command whose help used to crash, and the command list."""
    script = str(BIN / "telecatch")
    run = subprocess.run([script, "eval-teleop", "--help"], cwd=tmp_path, env=_env(), capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert _names_all(run.stdout, _field_names(cli.COMMANDS["eval-teleop"].config)) == []
    assert not [w for w in NOISE if w in run.stderr], run.stderr[-3000:]
    usage = subprocess.run([script], cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=120)
    assert usage.returncode == 0 and all(f"  {n} " in usage.stdout for n in cli.COMMANDS)


def test_preset_error_names_the_shipped_presets(tmp_path):
    run = subprocess.run([str(BIN / "telecatch"), "pipeline", "--preset=nope"], cwd=tmp_path, env=_env(),
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0
    assert "unknown --preset='nope'; expected one of ['demo', 'paper']" in run.stderr


def test_lerobot_clis_list_our_types_without_a_traceback(tmp_path):
    """LeRobot's own CLIs, no ``--discover_packages_path``: the env package's extensions register our
    policies / teleoperators; the torchcodec probe (``lerobot-train``'s DatasetConfig) prints no traceback."""
    expected = {"lerobot-train": ["dp_u3r", "dp3"], "lerobot-eval": ["dp_u3r", "dp3", "telecatch"],
                "lerobot-teleoperate": ["telecatch_glove_udp", "telecatch_glove_replay", "telecatch_synthetic"]}
    procs = {name: subprocess.Popen([str(BIN / name), "--help"], cwd=tmp_path, env=_env(), stdout=subprocess.PIPE,
                                    stderr=subprocess.PIPE, text=True) for name in expected}
    for name, proc in procs.items():
        out, err = proc.communicate(timeout=600)
        assert proc.returncode == 0, f"{name}: {err[-3000:]}"
        missing = [t for t in expected[name] if not re.search(rf"\b{t}\b", out)]
        assert missing == [], f"{name} --help does not list {missing}"
        assert not [w for w in NOISE if w in err], f"{name}: {err[-3000:]}"


def test_telecatch_list_prints_no_traceback(tmp_path):
    run = subprocess.run([str(BIN / "telecatch"), "list"], cwd=tmp_path, env=_env(), capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "shadow" in run.stdout
    assert not [w for w in NOISE if w in run.stderr], run.stderr[-3000:]


def test_torchcodec_fallback_is_one_info_line(caplog):
    """LeRobot still decides the backend; where torchcodec cannot load (this machine: no FFmpeg shared
    libraries) its ~120-line warning becomes one INFO line naming the cause and ``pyav``."""
    from lerobot.utils.import_utils import get_safe_default_video_backend

    quiet_torchcodec_fallback()
    quiet_torchcodec_fallback()   # idempotent: one filter
    logger = logging.getLogger("lerobot.utils.import_utils")
    assert sum(type(f).__name__ == "TorchcodecFallbackFilter" for f in logger.filters) == 1
    try:
        import torchcodec  # noqa: F401
        loads = True
    except (ImportError, OSError, RuntimeError):
        loads = False
    with caplog.at_level(logging.INFO, logger="lerobot.utils.import_utils"):
        backend = get_safe_default_video_backend()
    records = [r for r in caplog.records if r.name == "lerobot.utils.import_utils"]
    if loads:
        assert backend == "torchcodec" and records == []
        return
    assert backend == VIDEO_BACKEND == "pyav"
    assert len(records) == 1 and records[0].levelno == logging.INFO
    message = records[0].getMessage()
    assert "\n" not in message and "Traceback" not in message and "pyav" in message
    assert "cannot open shared object file" in message or "torchcodec" in message
    with caplog.at_level(logging.WARNING, logger="lerobot.utils.import_utils"):
        caplog.clear()
        get_safe_default_video_backend()
    assert [r for r in caplog.records if r.name == "lerobot.utils.import_utils"] == []

"""Every command in the README is real: each `telecatch ...` line parses with that command's own config
(so every flag exists and every value has the right type), and every flag of a `lerobot-*`,
`accelerate` or `torchrun` line is used by a test that runs that CLI for real (or by the pipeline,
which runs `lerobot-train` itself)."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import draccus
import pytest

from lerobot_telecatch.cli import COMMANDS, _load, expand_bool_flags, expand_preset

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    """The shell commands of the README's ```bash blocks and inline `...` spans, continuations joined."""
    text = (ROOT / "README.md").read_text()
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        joined = re.sub(r"\\\n\s*", " ", block)
        commands += [line.split(" # ")[0].strip() for line in joined.splitlines()]
    commands += [m.replace("\n", " ") for m in re.findall(r"`((?:telecatch|lerobot-\w+|accelerate|torchrun) [^`]+)`", text)]
    return [c for c in commands if c and not c.startswith("#")]


def _telecatch_commands() -> list[str]:
    return [c for c in readme_commands() if c.startswith("telecatch ")]


def _parse_args(command: str) -> tuple[str, list[str]]:
    tokens = shlex.split(command.replace("[--dry_run=true]", "--dry_run=true"))
    args = [t for t in tokens[2:] if t != "..." and not t.startswith("<")]
    return tokens[1], args


def test_readme_has_commands_for_every_stage():
    names = {_parse_args(c)[0] for c in _telecatch_commands()}
    assert {"list", "baselines", "train-rl", "eval-expert", "collect", "push", "eval-mse", "pipeline"} <= names


@pytest.mark.parametrize("command", _telecatch_commands())
def test_readme_telecatch_command_parses(command):
    name, args = _parse_args(command)
    assert name in COMMANDS, f"README uses an unknown command: {command}"
    config_cls = _load(COMMANDS[name].config)
    cfg = draccus.parse(config_class=config_cls, args=expand_bool_flags(config_cls, expand_preset(name, args)))
    assert cfg is not None


def _tested_text() -> str:
    parts = [p.read_text() for p in (ROOT / "tests").glob("test_*.py") if p.name != Path(__file__).name]
    parts.append((ROOT / "lerobot_telecatch/pipeline/stages.py").read_text())
    return "\n".join(parts)


def test_every_flag_of_the_readme_lerobot_commands_is_exercised():
    tested = _tested_text()
    flags = set()
    for command in readme_commands():
        if re.match(r"(lerobot-(train|eval)|accelerate|torchrun)\b", command):
            flags |= {m for m in re.findall(r"(--[\w.]+)", command)}
    assert flags, "no lerobot-* commands found in the README"
    missing = sorted(f for f in flags if f not in tested)
    assert not missing, f"README flags no test runs: {missing}"


def test_telecatch_list_json_runs(capsys):
    import json

    from lerobot_telecatch.cli import main

    assert main(["list", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    hands = {h["name"] for h in listed["hands"]}
    assert {"shadow", "linker16", "linker20"} <= hands
    assert {o["name"] for o in listed["objects"]} >= {"ball", "truck", "eraser", "telephone", "bottle"}
    kinds = {c["name"]: c["kind"] for c in listed["checkpoints"]}
    assert kinds["expert_shadow"] == "expert (PPO)" and kinds["dp_u3r_shadow"] == "policy (dp_u3r)"
    assert all(Path(c["path"]).is_dir() for c in listed["checkpoints"])


def test_telecatch_list_checkpoint_prints_the_folder_or_names_the_choices(capsys):
    from lerobot_telecatch.cli import main
    from lerobot_telecatch.core.resources import package_file

    assert main(["list", "--checkpoint=dp_u3r_shadow"]) == 0
    assert Path(capsys.readouterr().out.strip()) == package_file("checkpoints/dp_u3r_shadow")
    with pytest.raises(ValueError, match=r"`checkpoint`='nope'.*expert_shadow"):
        main(["list", "--checkpoint=nope"])

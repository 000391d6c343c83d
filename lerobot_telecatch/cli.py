"""``telecatch`` command line: ``telecatch <command> [--field=value ...]`` (configs parsed by draccus).

Each command is a dataclass config plus a function; ``telecatch <command> --help`` lists its fields.
"""
from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass

import draccus

from .core.video_backend import quiet_torchcodec_fallback


@dataclass(frozen=True)
class Command:
    name: str
    target: str        # "module:function"; the function takes one config dataclass
    config: str        # "module:ConfigClass"
    summary: str


COMMANDS = {c.name: c for c in [
    Command("list", "lerobot_telecatch.commands.list_assets:run", "lerobot_telecatch.commands.list_assets:ListConfig",
            "print the hands (DoF, actuators) and objects (split, mass, size)"),
    Command("demo", "lerobot_telecatch.commands.demo:run", "lerobot_telecatch.commands.demo:DemoConfig",
            "roll out episodes on a few objects; write a video, a PNG and a summary"),
    Command("baselines", "lerobot_telecatch.commands.baselines:run",
            "lerobot_telecatch.commands.baselines:BaselinesConfig",
            "success rates of the still-hand and fixed-time-grasp baselines (with 95% CIs)"),
    Command("train-rl", "lerobot_telecatch.expert.train:run", "lerobot_telecatch.expert.train:TrainRLConfig",
            "train the PPO expert (rsl-rl) on the vectorised env"),
    Command("eval-expert", "lerobot_telecatch.expert.evaluate:run", "lerobot_telecatch.expert.evaluate:EvalExpertConfig",
            "per-object success rate of an expert checkpoint, with 95% CIs"),
    Command("collect", "lerobot_telecatch.expert.collect:run", "lerobot_telecatch.expert.collect:CollectConfig",
            "roll the expert out, keep trajectories passing Q(tau), write a LeRobotDataset v3"),
    Command("check-actions", "lerobot_telecatch.expert.action_saturation:run",
            "lerobot_telecatch.expert.action_saturation:CheckActionsConfig",
            "how often each action dimension of a dataset sits at its bounds (exit 1 over the limit)"),
    Command("push", "lerobot_telecatch.expert.push:run", "lerobot_telecatch.expert.push:PushConfig",
            "upload a collected dataset and its card to the Hugging Face Hub"),
    Command("eval-mse", "lerobot_telecatch.policies.eval_mse:run", "lerobot_telecatch.policies.eval_mse:EvalMSEConfig",
            "Table 2: noise-prediction and denoised-action MSE per object on the validation split"),
    Command("probe", "lerobot_telecatch.policies.feature_probe:run",
            "lerobot_telecatch.policies.feature_probe:ProbeConfig",
            "linear probes from a point encoder's global feature to object category, position, orientation"),
    Command("eval-teleop", "lerobot_telecatch.daim.eval_teleop:run", "lerobot_telecatch.daim.eval_teleop:EvalTeleopConfig",
            "Tele-Pure vs policy-only vs Tele-Catch success tables with the synthetic operator"),
    Command("teleop", "lerobot_telecatch.daim.live:run", "lerobot_telecatch.daim.live:TeleopConfig",
            "live 60 Hz loop: sim + teleoperator + policy + DAIM"),
    Command("pipeline", "lerobot_telecatch.pipeline.run:run", "lerobot_telecatch.pipeline.config:PipelineConfig",
            "the whole pipeline (collect, train, evaluate, report); --preset=demo | paper"),
]}
PRESET_KINDS = {"pipeline": "pipeline"}   # command -> the shipped config kind its --preset names


def expand_preset(name: str, args: list[str]) -> list[str]:
    """``--preset=<p>`` -> ``--config_path=<configs/<kind>/<p>.json>`` for commands with presets (a
    working-directory ``configs/<kind>/<p>.json`` if there is one, else the shipped one; see
    ``core.resources``); the preset name is kept in the config's ``preset`` field. Without ``--preset``
    or ``--config_path`` the dataclass defaults apply."""
    if name not in PRESET_KINDS:
        return args
    from .core.resources import config_names, config_path

    kind, out = PRESET_KINDS[name], []
    for arg in args:
        if arg.startswith("--preset="):
            preset = arg.split("=", 1)[1]
            path = config_path(f"configs/{kind}/{preset}.json")
            if not path.is_file():
                raise SystemExit(f"telecatch {name}: unknown --preset={preset!r}; "
                                 f"expected one of {config_names(kind)}")
            out += [f"--config_path={path}", f"--preset={preset}"]
        else:
            out.append(arg)
    return out


def resolve_config_path(args: list[str]) -> list[str]:
    """``--config_path=configs/<kind>/<name>.json`` names the shipped config when no such file exists
    from the working directory (``telecatch train-rl --config_path=configs/expert/shadow.json`` works
    outside a checkout); any other path is passed on as given."""
    from .core.resources import config_path

    out = []
    for arg in args:
        if arg.startswith("--config_path=configs/"):
            arg = f"--config_path={config_path(arg.split('=', 1)[1])}"
        out.append(arg)
    return out


def expand_bool_flags(config_cls, args: list[str]) -> list[str]:
    """A bare ``--flag`` naming a top-level bool field means ``--flag=true`` (``telecatch list --json``)."""
    import dataclasses
    import typing

    hints = typing.get_type_hints(config_cls)
    bools = {f.name for f in dataclasses.fields(config_cls) if hints.get(f.name) is bool}
    out = []
    for i, arg in enumerate(args):
        nxt = args[i + 1] if i + 1 < len(args) else None
        bare = arg.startswith("--") and "=" not in arg and (nxt is None or nxt.startswith("--"))
        out.append(f"{arg}=true" if bare and arg[2:] in bools else arg)
    return out


def _load(path: str):
    module, attr = path.split(":")
    return getattr(importlib.import_module(module), attr)


def _usage() -> str:
    width = max(len(n) for n in COMMANDS)
    lines = ["usage: telecatch <command> [--field=value ...]", "", "commands:"]
    lines += [f"  {c.name:<{width}}  {c.summary}" for c in COMMANDS.values()]
    lines += ["", "telecatch <command> --help lists the command's options."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(_usage())
        return 0
    name, rest = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"telecatch: unknown command {name!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    command = COMMANDS[name]
    args = expand_preset(name, resolve_config_path(rest))  # before the heavy imports: a bad preset fails fast
    quiet_torchcodec_fallback()  # LeRobot's torchcodec probe: one INFO line, not a traceback (core/video_backend)
    try:
        # our LeRobot types (policies, teleoperators, operator env), registered before any command module
        # imports the env (which would otherwise load them from the middle of that module's import)
        importlib.import_module("lerobot_telecatch.plugins")
        config_cls = _load(command.config)
        target = _load(command.target)
    except (ImportError, AttributeError) as err:
        print(f"telecatch {name}: not available in this install ({err})", file=sys.stderr)
        return 2
    args = expand_bool_flags(config_cls, args)
    cfg = draccus.parse(config_class=config_cls, args=args, prog=f"telecatch {name}")
    result = target(cfg)
    return int(result) if isinstance(result, int) else 0


if __name__ == "__main__":
    sys.exit(main())

"""``telecatch`` command line: ``telecatch <command> [--field=value ...]`` (configs parsed by draccus).

Each command is a dataclass config plus a function; ``telecatch <command> --help`` lists its fields.
"""
from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass

import draccus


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
    Command("push", "lerobot_telecatch.expert.push:run", "lerobot_telecatch.expert.push:PushConfig",
            "upload a collected dataset and its card to the Hugging Face Hub"),
    Command("eval-mse", "lerobot_telecatch.policies.eval_mse:run", "lerobot_telecatch.policies.eval_mse:EvalMSEConfig",
            "Table 2: noise-prediction and denoised-action MSE per object on the validation split"),
    Command("eval-teleop", "lerobot_telecatch.daim.eval_teleop:run", "lerobot_telecatch.daim.eval_teleop:EvalTeleopConfig",
            "Tele-Pure vs policy-only vs Tele-Catch success tables with the synthetic operator"),
    Command("teleop", "lerobot_telecatch.daim.live:run", "lerobot_telecatch.daim.live:TeleopConfig",
            "live 60 Hz loop: sim + teleoperator + policy + DAIM"),
]}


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
    try:
        config_cls = _load(command.config)
        target = _load(command.target)
    except (ImportError, AttributeError) as err:
        print(f"telecatch {name}: not available in this install ({err})", file=sys.stderr)
        return 2
    cfg = draccus.parse(config_class=config_cls, args=rest, prog=f"telecatch {name}")
    result = target(cfg)
    return int(result) if isinstance(result, int) else 0


if __name__ == "__main__":
    sys.exit(main())

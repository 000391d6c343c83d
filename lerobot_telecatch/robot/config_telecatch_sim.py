"""``--robot.type=telecatch_sim``: the catching sim behind LeRobot's Robot contract (see ``telecatch_sim``)."""
from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.robots.config import RobotConfig

CONTROL_HZ = 60  # the env's control rate (CatchConfig.control_hz): the only fps the sim runs at


@RobotConfig.register_subclass("telecatch_sim")
@dataclass(kw_only=True)
class TelecatchSimConfig(RobotConfig):
    """hand: ``shadow`` / ``linker16`` / ``linker20``. objects: catalogue names or .obj / .stl paths, cycled
    per catch (catch k catches ``objects[k % len(objects)]`` with env seed ``seed + k``). launch_mode:
    ``drop`` / ``throw_x`` / ``throw``. episode_steps: control ticks per catch (the paper's 50 = 0.83 s).
    operator (for DAIM in lerobot-rollout): a synthetic profile (``novice`` / ``expert`` / ``ideal`` / a JSON
    path), ``udp[:PORT]`` or ``replay:PATH``; adds ``observation.teleop_action`` / ``teleop_valid`` /
    ``object_dynamics`` (``operator_dynamics``: ``sim`` = the sim's velocities, ``estimate`` = finite
    differences of the observed pose) / ``object_relative`` (the ``handover``, ``guarded``, ``steady``, ``anchored`` and ``adaptive`` mixers'). log_dir: ``catches.jsonl`` there, one line per finished catch."""

    hand: str = "shadow"
    objects: list[str] = field(default_factory=lambda: ["ball"])
    launch_mode: str = "throw"
    episode_steps: int = 50
    seed: int = 0
    point_cloud: bool = True
    randomize: bool = True
    fps: int = CONTROL_HZ
    operator: str | None = None
    operator_seed: int = 0
    operator_dynamics: str = "sim"
    pause_s: float = 1.0   # recording: the still sim between catches (LeRobot's reset phase, at most reset_time_s)
    deadline_tolerance: float = 0.1  # a tick is late when it starts > (1 + this) periods after the last
    log_dir: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        from lerobot_env_telecatch.config import LAUNCH_MODES
        from lerobot_env_telecatch.hands import get_hand
        from lerobot_env_telecatch.objects import get_object

        if self.fps != CONTROL_HZ:
            raise ValueError(f"--robot.fps={self.fps}: the catching sim steps at {CONTROL_HZ} Hz; expected "
                             f"--robot.fps={CONTROL_HZ} (and --dataset.fps={CONTROL_HZ} / --fps={CONTROL_HZ})")
        if not self.objects:
            raise ValueError("--robot.objects is empty; expected a list of object names, e.g. '[ball,teapot]'")
        for name in self.objects:
            try:
                get_object(name)
            except ValueError as err:
                raise ValueError(f"--robot.objects: {err}") from None
        try:
            get_hand(self.hand)
        except (KeyError, ValueError) as err:
            raise ValueError(f"--robot.hand: {err}") from None
        if self.launch_mode not in LAUNCH_MODES:
            raise ValueError(f"--robot.launch_mode={self.launch_mode!r}; expected one of {LAUNCH_MODES}")
        if self.operator_dynamics not in ("sim", "estimate"):
            raise ValueError(f"--robot.operator_dynamics={self.operator_dynamics!r}; expected 'sim' or 'estimate'")
        if not self.pause_s >= 0:
            raise ValueError(f"--robot.pause_s={self.pause_s}; expected seconds >= 0")
        if not self.deadline_tolerance >= 0:
            raise ValueError(f"--robot.deadline_tolerance={self.deadline_tolerance}; expected a fraction >= 0")

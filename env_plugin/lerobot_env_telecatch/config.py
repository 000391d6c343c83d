"""The catching task's settings, in one dataclass (every threshold is defined here, once)."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from .object_state import TrackerConfig, check_object_state

LAUNCH_MODES = ("drop", "throw_x", "throw")


@dataclass
class LaunchConfig:
    """Where and how the object is launched, relative to the palm at reset.

    The landing point (where the object's centre would cross the palm's height if nothing stopped it)
    is sampled in an annulus around the palm centre, so a still hand misses most launches:
    ``landing_radius`` = (min, max) metres. ``height`` = drop height of the object centre above the
    palm (m). ``speed`` = horizontal launch speed (m/s) for the throw modes; ``drop`` ignores it.
    ``throw_x`` throws along +-x (the paper's x-axis case); ``throw`` from any horizontal direction.
    """

    mode: str = "throw"
    landing_radius: tuple[float, float] = (0.06, 0.13)
    height: tuple[float, float] = (0.22, 0.40)
    speed: tuple[float, float] = (0.4, 1.0)
    spin: float = 3.0            # max initial angular speed per axis (rad/s)
    position_noise: float = 0.01  # the paper's posNoise (m), added to the start position


@dataclass
class RandomizationConfig:
    """Per-episode domain randomisation (the paper's Appendix table). Scales are uniform ranges."""

    enabled: bool = True
    object_mass_scale: tuple[float, float] = (0.5, 1.5)
    hand_mass_scale: tuple[float, float] = (0.5, 1.5)
    friction_scale: tuple[float, float] = (0.7, 1.3)
    object_scale: tuple[float, float] = (0.95, 1.05)
    joint_position_noise: float = 0.2  # the paper's dofPosRandom (rad), clipped to joint ranges


@dataclass
class SuccessConfig:
    """Success / drop definitions (documented in README: 'Success and drop').

    success: over each of the final ``hold_steps`` control steps the object touches the hand (within
    ``contact_distance``) and its
    centre is within ``tolerance`` of the palm site (the paper's successTolerance = 0.1 m), and it
    was never dropped. drop: the object centre falls ``drop_below`` metres below the palm's height
    at reset, or it touches the floor; the episode then terminates.
    """

    tolerance: float = 0.10
    hold_steps: int = 10
    drop_below: float = 0.10
    # "touches": a hand geom within this distance (m) of the object at the end of the control step.
    # Implemented as MuJoCo gap (margin 0) on the object geoms, so near-contacts are reported but exert no
    # force; without it a ball resting in the palm "loses contact" on half the steps as it jitters.
    contact_distance: float = 0.005


@dataclass
class CatchConfig:
    hand: str = "shadow"
    object: str = "ball"
    episode_steps: int = 50          # the paper's episodeLength (60 Hz -> 0.83 s)
    control_hz: int = 60
    physics_dt: float = 1.0 / 300.0  # 5 physics substeps per control step
    point_cloud: bool = True
    n_points: int = 1300
    launch: LaunchConfig = field(default_factory=LaunchConfig)
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    success: SuccessConfig = field(default_factory=SuccessConfig)
    # what the environment_state observation tells about the object: privileged | tracked | none
    # (object_state.py); the tracker's noise, latency and dropouts for "tracked"
    object_state: str = "privileged"
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    render_width: int = 320
    render_height: int = 240
    # False drops the hand's visual-only meshes (they never collide): smaller, faster models for
    # headless RL; render() then shows the collision geoms instead.
    visual_meshes: bool = True

    def __post_init__(self) -> None:
        check_object_state(self.object_state)
        if self.launch.mode not in LAUNCH_MODES:
            raise ValueError(f"launch.mode={self.launch.mode!r}; expected one of {LAUNCH_MODES}")
        steps = self.control_hz * self.physics_dt
        n_sub = round(1.0 / steps)
        if n_sub < 1 or abs(n_sub * steps - 1.0) > 1e-6:
            raise ValueError(
                f"physics_dt={self.physics_dt} must divide the control period 1/{self.control_hz} s"
            )
        if self.episode_steps <= self.success.hold_steps:
            raise ValueError(
                f"episode_steps={self.episode_steps} must exceed success.hold_steps={self.success.hold_steps}"
            )
        if self.n_points < 1:
            raise ValueError(f"n_points={self.n_points}; expected a positive integer (paper: 1300)")

    @property
    def substeps(self) -> int:
        return round(1.0 / (self.control_hz * self.physics_dt))


def headless_config(launch_mode: str = "throw") -> CatchConfig:
    """The state-only setting of RL, expert evaluation and baselines: no point cloud, no visual meshes."""
    return CatchConfig(point_cloud=False, visual_meshes=False, launch=LaunchConfig(mode=launch_mode))


def make_config(hand: str = "shadow", object: str = "ball", launch_mode: str | None = None,
                episode_steps: int | None = None, point_cloud: bool | None = None,
                randomize: bool | None = None, config: CatchConfig | None = None,
                object_state: str | None = None) -> CatchConfig:
    """``config`` (default ``CatchConfig()``) with the env's keyword arguments applied (None: keep)."""
    cfg = config if config is not None else CatchConfig()
    cfg = replace(cfg, hand=hand, object=object)
    if launch_mode is not None:
        cfg = replace(cfg, launch=replace(cfg.launch, mode=launch_mode))
    if episode_steps is not None:
        cfg = replace(cfg, episode_steps=episode_steps)
    if point_cloud is not None:
        cfg = replace(cfg, point_cloud=point_cloud)
    if randomize is not None:
        cfg = replace(cfg, randomization=replace(cfg.randomization, enabled=randomize))
    if object_state is not None:
        cfg = replace(cfg, object_state=object_state)
    return cfg

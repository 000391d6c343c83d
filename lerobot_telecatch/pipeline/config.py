"""``telecatch pipeline`` configuration: one dataclass per stage, presets in ``configs/pipeline/``.

The defaults are the ``demo`` preset (``configs/pipeline/demo.json`` holds the same values, tested);
``--preset=paper`` reads ``configs/pipeline/paper.json``. The presets and the policy configs
(``train.config_dir``) ship inside the package (``lerobot_telecatch/configs``, found through
``core.resources``: a working-directory ``configs/...`` copy first, else the shipped file), so they work
from any folder of an installed package. Any field can be overridden on the command line
(``--train.steps=500``), as with every draccus config.
"""
from __future__ import annotations

from dataclasses import dataclass, field

STAGES = ("collect", "train", "table2", "teleop", "videos", "report")


@dataclass
class CollectStage:
    """Stage 1 (``telecatch collect``): the shipped expert's Q(tau)-filtered rollouts."""
    objects: list[str] = field(default_factory=lambda: ["ball", "teapot", "truck"])  # or ["train"]
    episodes_per_object: int = 30   # kept episodes (5:1 train/val split per object); paper: 6000
    workers: int = 2
    seed: int = 0
    launch_mode: str = "throw"
    # what observation.environment_state records (privileged | tracked | none; lerobot_env_telecatch/
    # object_state.py): the policies trained on it, and their evaluation, are in that setting
    object_state: str = "privileged"


@dataclass
class TrainStage:
    """Stage 2 (the real ``lerobot-train`` CLI): one run per policy config, on the train split."""
    policies: list[str] = field(default_factory=lambda: ["dp_u3r"])  # stems of configs/policies/<name>.json
    steps: int = 1500               # the demo's budget: ~6 min of lerobot-train on 2 CPU cores (256 points)
    batch_size: int = 32
    num_workers: int = 2
    save_freq: int = 500
    log_freq: int = 25
    seed: int = 1000
    config_dir: str = "configs/policies"  # a folder; relative: the working directory's, else the shipped one


@dataclass
class EvalStage:
    """Stages 3-4: Table 2 (``eval-mse``) and the teleoperation tables (``eval-teleop``)."""
    objects: list[str] = field(default_factory=list)           # default: the collected objects
    unseen_objects: list[str] = field(default_factory=list)    # e.g. ["unseen"] (eraser, telephone, bottle)
    trials: int = 15                 # per object and method (the paper: 15)
    seed: int = 0
    operators: list[str] = field(default_factory=lambda: ["novice"])
    operator_seed: int = 0
    mixers: list[str] = field(default_factory=lambda: ["daim"])  # daim | switch | forward_diffuse | teleop | handover | guarded | steady | anchored | adaptive, or a spec <mixer>:<field>=<value>,...
    intent: str | None = None        # "lift": one more run per operator where the operator also pursues a goal
                                     # only it knows (daim/intent.py); its table and Pareto plot in the report
    beta_v_sweep: list[float] = field(default_factory=list)    # the paper: [1, 10, 20]
    beta_w_sweep: list[float] = field(default_factory=list)    # the paper: [0.05, 0.1, 0.15]
    n_action_steps: int | None = 1   # actions executed per chunk at evaluation: 1 = re-plan every tick
                                     # (None: the checkpoint's 8; BENCHMARKS.md compares both)
    table2: bool = True
    mse_samples_per_object: int = 64
    # also evaluate the DP-U3R shipped for the hand (lerobot_telecatch/checkpoints/dp_u3r_<hand>, trained to
    # the recipe of its README), labelled "DP-U3R (shipped)", beside the policies this run trained
    shipped_policy: bool = True


@dataclass
class VideoStage:
    """Stage 5: side-by-side episodes, Tele-Pure (left) vs Tele-Catch (right), same env seed."""
    episodes: int = 2                # first objects of the evaluation, trial 0 each
    operator: str | None = None      # default: the first evaluated operator


@dataclass
class PipelineConfig:
    preset: str = "demo"             # the name written in the report (configs/pipeline/<preset>.json)
    out: str = "outputs/pipeline/demo"
    hands: list[str] = field(default_factory=lambda: ["shadow"])
    collect: CollectStage = field(default_factory=CollectStage)
    train: TrainStage = field(default_factory=TrainStage)
    evaluate: EvalStage = field(default_factory=EvalStage)
    videos: VideoStage = field(default_factory=VideoStage)
    force: list[str] = field(default_factory=list)   # stages to re-run although finished ("all" = every one)
    stop_after: str | None = None                    # run the stages up to and including this one
    progress: bool = True

    def __post_init__(self):
        bad = [s for s in (*self.force, *([self.stop_after] if self.stop_after else [])) if s not in (*STAGES, "all")]
        if bad:
            raise ValueError(f"unknown stage(s) {bad}; expected some of {list(STAGES)} or 'all'")
        if not self.hands:
            raise ValueError("hands: give at least one hand (e.g. ['shadow'])")

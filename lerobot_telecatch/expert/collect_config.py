"""What ``telecatch collect`` collects: its config, the expert checkpoint it rolls out, and the env it uses."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

from .checkpoint import shipped_expert_dir
from .quality import DEFAULT_DELTA
from .shards import n_val_episodes

# settings that change the data: a --resume must use the same values
FINGERPRINT_FIELDS = ("repo_id", "hand", "objects", "episodes_per_object", "val_fraction", "delta", "keep_all",
                      "max_attempts", "seed", "launch_mode", "episode_steps", "randomize", "shard_episodes",
                      "object_state")


@dataclass
class CollectConfig:
    root: str = "outputs/datasets/telecatch_shadow"  # the merged LeRobotDataset
    repo_id: str = "local/telecatch_shadow"
    checkpoint: str | None = None     # expert folder (expert.json + expert.safetensors); default: shipped
    hand: str = "shadow"
    objects: list[str] = field(default_factory=list)  # default: the objects the expert was trained on
    episodes_per_object: int = 12     # kept episodes per object (paper: 6000 = 5000 train + 1000 val)
    val_fraction: float = 1.0 / 6.0   # the paper's 5:1 train/val split, per object
    delta: float = DEFAULT_DELTA      # Q(tau) final object-palm distance threshold (m)
    keep_all: bool = False            # debug: keep the first attempt of every slot whatever Q(tau) says
    max_attempts: int = 20            # rollouts tried per episode slot before it is left empty
    seed: int = 0
    launch_mode: str = "throw"        # drop | throw_x | throw
    episode_steps: int = 50           # the paper's episodeLength
    randomize: bool = True            # the paper's domain randomisation
    # what observation.environment_state records: privileged | tracked | none (lerobot_env_telecatch/
    # object_state.py). The expert acts on the privileged state in every setting, so a seed gives the same
    # episodes (launches, actions) whichever is recorded.
    object_state: str = "privileged"
    workers: int = 1                  # worker processes (1 = collect in this process)
    num_nodes: int = 1                # split the units over this many machines (each runs one node_index) ...
    node_index: int = 0               # ... then `--resume` on a folder holding all their <root>.parts merges
    shard_episodes: int = 50          # slots per unit / shard
    resume: bool = False              # continue an interrupted collection (same settings)
    overwrite: bool = False           # delete an existing dataset / work folder first
    work_dir: str | None = None       # default: <root>.parts
    keep_parts: bool = False          # keep the shards after the merge
    progress: bool = True
    start_method: str = "fork"        # multiprocessing start method for workers (fork | spawn | forkserver)
    throttle_s: float = 0.0           # testing aid: sleep after each slot (to interrupt a run mid-way)


def check_config(cfg: CollectConfig, objects: list[str]) -> None:
    """One clear error for the first bad setting (objects: the resolved list)."""
    from lerobot_env_telecatch.object_state import check_object_state
    from lerobot_env_telecatch.objects import get_object

    for name in objects:
        get_object(name)  # fail early on a typo
    if cfg.workers < 1:
        raise ValueError(f"workers={cfg.workers}; expected >= 1")
    if not 0 <= cfg.node_index < cfg.num_nodes:
        raise ValueError(f"node_index={cfg.node_index} must be in [0, num_nodes={cfg.num_nodes})")
    if not cfg.delta > 0:
        raise ValueError(f"delta={cfg.delta}; expected > 0 (metres)")
    if cfg.max_attempts < 1:
        raise ValueError(f"max_attempts={cfg.max_attempts}; expected >= 1")
    n_val_episodes(cfg.episodes_per_object, cfg.val_fraction)  # validates val_fraction
    check_object_state(cfg.object_state, "object_state")


def resolve_checkpoint(cfg: CollectConfig) -> Path:
    folder = Path(cfg.checkpoint) if cfg.checkpoint else shipped_expert_dir(cfg.hand)
    folder = folder if folder.is_dir() else folder.parent
    for name in ("expert.json", "expert.safetensors"):
        if not (folder / name).exists():
            raise FileNotFoundError(f"expert checkpoint file {folder / name} is missing (pass --checkpoint=<folder "
                                    "with expert.json + expert.safetensors>, as written by `telecatch train-rl`)")
    return folder


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def catch_config(cfg: CollectConfig, object_name: str):
    from lerobot_env_telecatch.config import CatchConfig

    catch = CatchConfig(hand=cfg.hand, object=object_name, episode_steps=cfg.episode_steps, point_cloud=True,
                        visual_meshes=False)
    catch.launch.mode = cfg.launch_mode
    catch.randomization.enabled = cfg.randomize
    catch.object_state = cfg.object_state
    catch.__post_init__()  # validate the launch mode / episode length
    return catch


def make_env(cfg: CollectConfig, object_name: str):
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.objects import get_object

    return TelecatchEnv(hand=cfg.hand, object=get_object(object_name), config=catch_config(cfg, object_name),
                        render_mode=None)

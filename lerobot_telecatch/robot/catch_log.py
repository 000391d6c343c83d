"""Per-catch outcomes: one log line per catch, ``<log_dir>/catches.jsonl``, and the dataset's
``meta/telecatch_episodes.jsonl`` line (the collector's episode metadata file) for a recorded catch."""
from __future__ import annotations

import json
import logging
from dataclasses import asdict, dataclass, field
from pathlib import Path

_log = logging.getLogger(__name__)
EPISODES_META = "meta/telecatch_episodes.jsonl"  # the collector's file (lerobot_telecatch.expert.collect)


@dataclass
class CatchRecord:
    catch: int
    seed: int
    object: str
    hand: str
    launch_mode: str
    steps: int = 0
    success: bool = False
    dropped: bool = False
    finished: bool = False            # the catch ran to its end (False: the loop moved on before)
    deadlines: int = 0
    missed_deadlines: int = 0
    frames: int = 0                   # dataset frames stored for it (every stepped tick, when recording)
    held_ticks: int = 0               # ticks whose command was the last valid one (a silent teleoperator)
    object_path: list = field(default_factory=list)  # (steps + 1, 3) object positions, launch first

    def summary(self) -> str:
        outcome = "success" if self.success else ("drop" if self.dropped else "miss")
        if not self.finished:
            outcome = f"cut at step {self.steps}"
        return (f"catch {self.catch} ({self.object}, seed {self.seed}): {outcome}; missed deadlines "
                f"{self.missed_deadlines}/{self.deadlines}"
                + (f", held {self.held_ticks} ticks" if self.held_ticks else ""))

    def as_dict(self, with_path: bool = True) -> dict:
        out = asdict(self)
        if not with_path:
            out.pop("object_path")
        return out


def append_jsonl(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as fh:
        fh.write(json.dumps(record, sort_keys=True) + "\n")


def log_catch(record: CatchRecord, log_dir: str | None) -> None:
    _log.info("telecatch_sim %s", record.summary())
    if log_dir:
        append_jsonl(Path(log_dir) / "catches.jsonl", record.as_dict())


def write_episode_meta(root: Path, episode_index: int, record: CatchRecord, task: str | None) -> None:
    """The collector's metadata line for one recorded episode (split ``train``, source ``telecatch_sim``)."""
    meta = {**record.as_dict(with_path=False), "episode_index": episode_index, "split": "train",
            "task": task, "source": "telecatch_sim", "n_frames": record.frames}
    append_jsonl(Path(root) / EPISODES_META, meta)


def read_jsonl(path: Path) -> list[dict]:
    path = Path(path)
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]

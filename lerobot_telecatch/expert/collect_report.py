"""What ``telecatch collect`` reports: kept / discarded counts per object, the progress messages of its
workers, and the dataset's own metadata (``meta/telecatch_episodes.jsonl``, ``meta/telecatch_collection.json``,
the ``README.md`` card)."""
from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

from ..core.dataset_schema import CLOUD_GRID_M, FPS, SPLITS
from ..core.versions import stack_versions
from .action_saturation import dataset_saturation, saturation_warning
from .checkpoint import ExpertMeta
from .collect_config import CollectConfig, catch_config, file_sha256
from .journal import atomic_write_bytes, atomic_write_json
from .merge import DATA_FILE_COMPRESSION
from .shards import n_val_episodes

EPISODES_META = "meta/telecatch_episodes.jsonl"
COLLECTION_META = "meta/telecatch_collection.json"
RUN_ONLY_SETTINGS = ("progress", "throttle_s", "overwrite", "resume", "keep_parts", "start_method", "num_nodes",
                     "node_index", "work_dir")  # settings that do not describe the data


class Counts:
    def __init__(self, objects: list[str]):
        self.timing: dict[str, float] = {}  # seconds summed over workers (this session only)
        self.per = {o: {"kept": 0, "train": 0, "val": 0, "frames": 0, "discarded": 0, "dropped": 0, "too_far": 0,
                        "unfilled_slots": 0, "attempts": 0, "q_passed": 0}
                    for o in objects}

    def add(self, s: dict) -> None:
        c = self.per[s["object"]]
        c["attempts"] += len(s["discarded"]) + int(s["filled"])
        c["discarded"] += len(s["discarded"])
        c["q_passed"] += s["q_passed"]
        for r in s["discarded"]:
            c[r] += 1
        if s["filled"]:
            c["kept"] += 1
            c[s["split"]] += 1
            c["frames"] += s["n_frames"]
        else:
            c["unfilled_slots"] += 1

    def totals(self) -> dict:
        keys = next(iter(self.per.values())).keys()
        return {k: sum(c[k] for c in self.per.values()) for k in keys}

    def table(self) -> str:
        from ..stats import Rate

        lines = ["| object | kept (train/val) | discarded (dropped/too far) | unfilled slots | Q(tau) pass rate (95% CI) |",
                 "|---|---|---|---|---|"]
        for name, c in [*self.per.items(), ("**all**", self.totals())]:
            acc = Rate(c["q_passed"], c["attempts"]).fmt() if c["attempts"] else "-"
            lines.append(f"| {name} | {c['kept']} ({c['train']}/{c['val']}) | {c['discarded']} "
                         f"({c['dropped']}/{c['too_far']}) | {c['unfilled_slots']} | {acc} |")
        return "\n".join(lines)

    def summary(self, root: Path, cfg: CollectConfig, saturation: dict | None = None) -> str:
        """The text ``telecatch collect`` prints at the end (with ``saturation``'s action-bound warning, if any)."""
        tot = self.totals()
        warning = saturation_warning(saturation) if saturation else None
        return (f"\nQ(tau): no drop and final object-palm distance < delta = {cfg.delta} m"
                + (" (keep_all: filter OFF, failing episodes kept)" if cfg.keep_all else "") + "\n" + self.table()
                + f"\n\nwrote {root}: {tot['kept']} episodes ({tot['train']} train / {tot['val']} val), "
                  f"{tot['frames']} frames; discarded {tot['discarded']} rollouts ({tot['dropped']} dropped, "
                  f"{tot['too_far']} too far)" + (f"\n{warning}" if warning else ""))


def on_message(msg, counts: Counts, bar) -> None:
    """One worker message: a finished slot, a worker's stage timings, or a worker's traceback."""
    kind, payload = msg
    if kind == "slot":
        counts.add(payload)
        bar.update(1)
        tot = counts.totals()
        bar.set_postfix(kept=tot["kept"], discarded=tot["discarded"], refresh=False)
    elif kind == "timing":
        for k, v in payload.items():
            counts.timing[k] = counts.timing.get(k, 0.0) + v
    elif kind == "error":
        raise RuntimeError(f"a collect worker failed:\n{payload}")


def _collection(cfg: CollectConfig, root: Path, checkpoint: Path, expert_meta: ExpertMeta, episodes: list[dict],
                counts: Counts, wall_s: float) -> dict:
    from lerobot_env_telecatch.objects import get_object

    n_val = n_val_episodes(cfg.episodes_per_object, cfg.val_fraction)
    return {
        "settings": {k: v for k, v in asdict(cfg).items() if k not in RUN_ONLY_SETTINGS},
        "hand": cfg.hand, "objects": cfg.objects, "object_state": cfg.object_state,
        "tasks": {name: get_object(name).task for name in cfg.objects},
        "fps": FPS,
        "split": {"column": "episode_split", "values": {"0": "train", "1": "val"},
                  "train_per_object": cfg.episodes_per_object - n_val, "val_per_object": n_val},
        "split_episodes": {name: [e["episode_index"] for e in episodes if e["split"] == name] for name in SPLITS},
        "quality": {"formula": "Q(tau) = 1[no_drop(tau) and ||p_T^obj - p_T^palm||_2 < delta]", "delta_m": cfg.delta,
                    "filter_enabled": not cfg.keep_all, "max_attempts_per_episode": cfg.max_attempts},
        "counts": {"per_object": counts.per, "total": counts.totals()},
        "action_saturation": dataset_saturation(root),
        "storage": {"point_cloud": f"float32 metres on a {CLOUD_GRID_M} m grid (core.dataset_schema)",
                    "point_cloud_grid_m": CLOUD_GRID_M, "data_files": f"parquet, {DATA_FILE_COMPRESSION}, "
                                                                      "byte_stream_split floats"},
        "env": {"catch_config": json.loads(json.dumps(asdict(catch_config(cfg, cfg.objects[0])), default=str)),
                "env_plugin": "lerobot_env_telecatch"},
        "expert": {"checkpoint": str(checkpoint), "sha256": file_sha256(checkpoint / "expert.safetensors"),
                   "hand": expert_meta.hand, "objects": expert_meta.objects,
                   "train_command": expert_meta.train.get("command"), "train_seed": expert_meta.train.get("seed"),
                   "iterations": expert_meta.train.get("iterations")},
        "software": {"python": sys.version.split()[0], **stack_versions()},   # lerobot, mujoco, torch, ...
        "command": "telecatch collect " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["collect"] else None,
        "wall_s": round(wall_s, 1),
        "timing_s": {k: round(v, 3) for k, v in counts.timing.items()},
    }


def write_metadata(cfg: CollectConfig, root: Path, checkpoint: Path, expert_meta: ExpertMeta, episodes: list[dict],
                   counts: Counts, wall_s: float) -> dict:
    """The dataset's telecatch metadata files and its card; returns the collection record it wrote."""
    from .card import render_card

    lines = "".join(json.dumps(e, sort_keys=True) + "\n" for e in episodes)
    atomic_write_bytes(root / EPISODES_META, lines.encode())
    collection = _collection(cfg, root, checkpoint, expert_meta, episodes, counts, wall_s)
    atomic_write_json(root / COLLECTION_META, collection)
    (root / "README.md").write_text(render_card(root, repo_id=cfg.repo_id))
    return collection

"""``telecatch collect``: roll the expert out, keep the trajectories that pass Q(tau), write LeRobotDataset v3.

Per object, ``episodes_per_object`` episode slots are filled (paper: 5000 train + 1000 val successful
trajectories per object); a slot takes the first of up to ``max_attempts`` seeded rollouts with
Q(tau) = 1 (``quality.py``: no drop and final object-palm distance < ``delta``); the rejected rollouts
are counted as discarded (per object, by reason). The env runs with the paper's randomisation (launch
position / velocity / spin, object and hand mass, friction, object scale, joint-position noise; see
``lerobot_env_telecatch.config``) and the 1300-point depth-camera cloud.

Several ``--workers`` processes each take whole units (``shard_episodes`` consecutive slots of one
object), journal every finished slot atomically, turn each finished unit into a finalized LeRobot shard,
and at the end the shards are merged with LeRobot's ``aggregate_datasets`` into ``--root``. A run that is
interrupted (even by SIGKILL) keeps every finished slot: ``--resume`` continues from there and produces
the same dataset as an uninterrupted run (seeds depend only on (seed, object, slot, attempt)).

The last ``round(N / 6)`` slots of each object are the validation split (the paper's 5:1); train episodes
come first in the merged dataset, so ``meta/info.json`` ``splits`` holds both as episode ranges, and every
frame carries ``episode_split`` (0 = train, 1 = val).

Besides LeRobot's files the dataset gets ``meta/telecatch_episodes.jsonl`` (one line per episode: hand,
object, slot, split, seed, launch mode and launch, randomisation draws, Q(tau) verdict, attempts),
``meta/telecatch_collection.json`` (settings, expert, kept / discarded counts) and a ``README.md`` card.
"""
from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import queue as queue_mod
import shutil
import sys
import time
import traceback
import warnings
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from .checkpoint import ExpertMeta, shipped_expert_dir
from ..core.dataset_schema import FPS, SPLITS, dataset_features
from .journal import FRAME_KEYS, atomic_write_json, write_record
from .quality import DEFAULT_DELTA, quality_from_env_states
from .shards import Unit, WorkDir, build_shard, episode_seed, merge_shards, n_val_episodes, plan_units

EPISODES_META = "meta/telecatch_episodes.jsonl"
COLLECTION_META = "meta/telecatch_collection.json"
# settings that change the data: a --resume must use the same values
FINGERPRINT_FIELDS = ("repo_id", "hand", "objects", "episodes_per_object", "val_fraction", "delta", "keep_all",
                      "max_attempts", "seed", "launch_mode", "episode_steps", "randomize", "shard_episodes")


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


# ---------------------------------------------------------------------------------------------- helpers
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
    catch.__post_init__()  # validate the launch mode / episode length
    return catch


def make_env(cfg: CollectConfig, object_name: str):
    from lerobot_env_telecatch.catch_env import TelecatchEnv
    from lerobot_env_telecatch.objects import get_object

    return TelecatchEnv(hand=cfg.hand, object=get_object(object_name), config=catch_config(cfg, object_name),
                        render_mode=None)


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return [float(v) for v in x.ravel()]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


# ---------------------------------------------------------------------------------------------- rollouts
def rollout_slot(env, expert, cfg: CollectConfig, unit: Unit, slot: int, split: int) -> tuple[dict, dict | None]:
    """Fill one episode slot: seeded attempts until one passes Q(tau). Returns (meta, frames or None)."""
    from .evaluate import run_expert_episode

    trained = list(expert.meta.objects)
    expert_slot = trained.index(unit.object) if unit.object in trained else -1
    attempts, kept = [], None
    for attempt in range(cfg.max_attempts):
        seed = episode_seed(cfg.seed, unit.object, slot, attempt)
        buf: dict[str, list] = {k: [] for k in FRAME_KEYS}
        dropped: list[bool] = []

        def on_step(obs, action, reward, terminated, truncated, info):
            buf["state"].append(np.asarray(obs["agent_pos"], dtype=np.float32))
            buf["environment_state"].append(np.asarray(obs["environment_state"], dtype=np.float32))
            buf["point_cloud"].append(np.asarray(obs["point_cloud"], dtype=np.float32))
            buf["action"].append(np.asarray(action, dtype=np.float32))
            buf["reward"].append(np.float32(reward))
            buf["success"].append(bool(info["is_success"]))
            buf["done"].append(bool(terminated or truncated))
            dropped.append(bool(info["dropped"]))

        info = run_expert_episode(env, expert, expert_slot, len(trained), seed, on_step)
        verdict = quality_from_env_states(dropped, env.environment_state(), cfg.delta)
        record = {"attempt": attempt, "seed": seed, "n_frames": len(dropped), "success": bool(info["is_success"]),
                  **verdict.as_dict()}
        attempts.append(record)
        if verdict.accepted or cfg.keep_all:
            launch = env.last_launch
            kept = {
                "hand": cfg.hand, "object": unit.object, "object_index": unit.object_index, "slot": slot,
                "split": SPLITS[split], "attempt": attempt, "seed": seed, "launch_mode": cfg.launch_mode,
                "task": env.task_description, "n_frames": len(dropped), "success": bool(info["is_success"]),
                "q_accepted": verdict.accepted, "dropped": verdict.dropped,
                "final_object_palm_distance": verdict.final_distance, "delta": cfg.delta,
                "launch": {k: _jsonable(getattr(launch, k)) for k in ("pos", "quat", "lin_vel", "ang_vel", "landing")},
                "randomization": {k: _jsonable(v) for k, v in asdict(env.episode_params).items()},
            }
            frames = {k: np.stack(v) if k in ("state", "environment_state", "point_cloud", "action")
                      else np.asarray(v) for k, v in buf.items()}
            kept["attempts"] = attempts
            return kept, frames
    meta = {"hand": cfg.hand, "object": unit.object, "object_index": unit.object_index, "slot": slot,
            "split": SPLITS[split], "attempt": None, "n_frames": 0, "q_accepted": False, "attempts": attempts}
    return meta, None


def _die_with_parent() -> None:
    """Linux: get SIGKILLed when the parent dies (a killed collector leaves no orphan workers)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001
        pass


def collect_units(cfg_dict: dict, checkpoint: str, work_root: str, units: list[Unit], features: dict, emit,
                  parent_pid: int | None = None) -> None:
    """Worker body: fill every pending slot of ``units`` (journaling each) and build their shards."""
    import torch

    from .checkpoint import ExpertPolicy

    torch.set_num_threads(1)
    cfg = CollectConfig(**cfg_dict)
    work = WorkDir(work_root)
    expert = ExpertPolicy.load(checkpoint)
    envs: dict[str, object] = {}
    timing = {"rollout_s": 0.0, "journal_s": 0.0, "shard_s": 0.0}
    for unit in units:
        if work.is_done(unit):
            continue
        done = set(work.journaled_slots(unit))
        for slot in unit.slots:
            if slot in done:
                continue
            if parent_pid is not None and os.getppid() != parent_pid:
                os._exit(1)  # the collector is gone: stop (everything finished is journaled)
            if unit.object not in envs:
                envs[unit.object] = make_env(cfg, unit.object)
            split = SPLITS.index(unit.split)
            t0 = time.perf_counter()
            meta, frames = rollout_slot(envs[unit.object], expert, cfg, unit, slot, split)
            t1 = time.perf_counter()
            write_record(work.record_path(unit, slot), meta, frames)
            timing["rollout_s"] += t1 - t0
            timing["journal_s"] += time.perf_counter() - t1
            emit(("slot", _slot_summary(meta)))
            if cfg.throttle_s > 0:
                time.sleep(cfg.throttle_s)
        t0 = time.perf_counter()
        build_shard(work, unit, cfg.repo_id, features, robot_type=cfg.hand)
        timing["shard_s"] += time.perf_counter() - t0
        emit(("unit", unit.name))
    for env in envs.values():
        env.close()
    emit(("timing", timing))


def _worker_main(cfg_dict, checkpoint, work_root, units, features, q, parent_pid) -> None:
    _die_with_parent()
    try:
        collect_units(cfg_dict, checkpoint, work_root, units, features, q.put, parent_pid)
    except BaseException:  # noqa: BLE001
        q.put(("error", traceback.format_exc()))
        raise


def _slot_summary(meta: dict) -> dict:
    reasons = [a["reason"] for a in meta["attempts"]]
    filled = meta.get("attempt") is not None
    return {"object": meta["object"], "filled": filled, "split": meta["split"],
            "n_frames": meta.get("n_frames", 0), "q_passed": sum(bool(a["accepted"]) for a in meta["attempts"]),
            # the kept attempt is not a discard (even with keep_all, where it may fail Q)
            "discarded": [r for i, r in enumerate(reasons) if not (filled and i == meta["attempt"])]}


# ---------------------------------------------------------------------------------------------- counts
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


# ---------------------------------------------------------------------------------------------- run
def _manifest(cfg: CollectConfig, checkpoint: Path, objects: list[str]) -> dict:
    fp = {k: getattr(cfg, k) for k in FINGERPRINT_FIELDS}
    fp["objects"] = list(objects)
    fp["expert_sha256"] = file_sha256(checkpoint / "expert.safetensors")
    return fp


def _prepare_work(cfg: CollectConfig, root: Path, work: WorkDir, manifest: dict) -> None:
    if cfg.overwrite:
        shutil.rmtree(root, ignore_errors=True)
        shutil.rmtree(work.root, ignore_errors=True)
    if root.exists():
        raise FileExistsError(f"{root} already exists (pass --overwrite to replace it, or another --root)")
    if work.manifest.exists():
        if not cfg.resume and cfg.num_nodes == 1:
            raise FileExistsError(f"an interrupted collection is in {work.root}: pass --resume to continue it or "
                                  "--overwrite to start again")
        old = json.loads(work.manifest.read_text())
        diff = {k: (old.get(k), v) for k, v in manifest.items() if old.get(k) != v}
        if diff:
            raise ValueError(f"--resume with different settings than the interrupted run in {work.root}: "
                             + ", ".join(f"{k}: was {a!r}, now {b!r}" for k, (a, b) in diff.items()))
    else:
        if work.root.exists() and any(work.root.iterdir()):
            raise FileExistsError(f"{work.root} exists and is not a collection work folder")
        atomic_write_json(work.manifest, manifest)


def run(cfg: CollectConfig) -> int:
    from lerobot_env_telecatch.objects import get_object

    t0 = time.time()
    checkpoint = resolve_checkpoint(cfg)
    expert_meta = ExpertMeta(**json.loads((checkpoint / "expert.json").read_text()))
    if expert_meta.hand != cfg.hand:
        raise ValueError(f"the expert in {checkpoint} drives hand {expert_meta.hand!r}, not --hand={cfg.hand!r}")
    objects = list(cfg.objects) or list(expert_meta.objects)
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
    cfg = replace(cfg, objects=objects)
    root = Path(cfg.root)
    work = WorkDir(cfg.work_dir or f"{root}.parts")
    manifest = _manifest(cfg, checkpoint, objects)
    if cfg.resume and (root / COLLECTION_META).exists():  # complete (killed at most before the parts cleanup)
        if work.root.exists() and not cfg.keep_parts:
            shutil.rmtree(work.root, ignore_errors=True)
        print(f"{root} is already complete; nothing to resume")
        return 0
    _prepare_work(cfg, root, work, manifest)

    env0 = make_env(cfg, objects[0])
    features = dataset_features(env0.state_names, env0.action_names, n_points=env0.cfg.n_points)
    env0.close()
    units = plan_units(objects, cfg.episodes_per_object, cfg.shard_episodes,
                       n_val_episodes(cfg.episodes_per_object, cfg.val_fraction))
    counts = Counts(objects)
    mine = [u for i, u in enumerate(units) if i % cfg.num_nodes == cfg.node_index]
    pending, n_done = [], 0
    for unit in mine:
        for s in work.slot_summaries(unit):
            counts.add(_slot_summary(s))
            n_done += 1
        if work.is_done(unit):
            shutil.rmtree(work.journal_dir(unit), ignore_errors=True)  # killed between rename and cleanup
        else:
            pending.append(unit)
    total = sum(len(u.slots) for u in mine)
    if cfg.resume:
        print(f"resuming: {n_done}/{total} episode slots already done, {len(pending)}/{len(mine)} units pending")

    from tqdm import tqdm

    cfg_dict = asdict(cfg)
    n_workers = min(cfg.workers, len(pending)) if pending else 0
    if n_workers <= 1:
        bar = tqdm(total=total, initial=n_done, desc=f"collect {cfg.hand}", disable=not cfg.progress,
                   file=sys.stderr, dynamic_ncols=True)

        def emit(msg):
            _on_message(msg, counts, bar)

        if pending:
            collect_units(cfg_dict, str(checkpoint), str(work.root), pending, features, emit)
        bar.close()
    else:
        _run_workers(cfg, cfg_dict, checkpoint, work, pending, features, counts, n_done, total, n_workers)

    missing = [u.name for u in units if not work.is_done(u)]
    if missing:  # other nodes' units
        print(f"node {cfg.node_index}/{cfg.num_nodes}: its {len(mine)} units are done; {len(missing)} units of "
              f"other nodes are not in {work.root} yet. Gather every node's {work.root.name}/units there, then "
              "run the same command with --resume (and --num_nodes=1) to merge.")
        return 0
    # the counts of the whole collection, from what is stored (every node, every session)
    session_timing, counts = counts.timing, Counts(objects)
    counts.timing = session_timing
    for unit in units:
        for s in work.slot_summaries(unit):
            counts.add(_slot_summary(s))
    # merge into <root>.merging, then rename: --root either does not exist or is complete
    merging = Path(f"{root}.merging")
    shutil.rmtree(merging, ignore_errors=True)
    t_merge = time.perf_counter()
    episodes = merge_shards(work, units, cfg.repo_id, merging)
    counts.timing["merge_s"] = time.perf_counter() - t_merge
    _write_metadata(cfg, merging, checkpoint, expert_meta, episodes, counts, time.time() - t0)
    os.replace(merging, root)
    if not cfg.keep_parts:
        shutil.rmtree(work.root, ignore_errors=True)
    print(f"\nQ(tau): no drop and final object-palm distance < delta = {cfg.delta} m"
          + (" (keep_all: filter OFF, failing episodes kept)" if cfg.keep_all else ""))
    print(counts.table())
    tot = counts.totals()
    print(f"\nwrote {root}: {tot['kept']} episodes ({tot['train']} train / {tot['val']} val), {tot['frames']} frames; "
          f"discarded {tot['discarded']} rollouts ({tot['dropped']} dropped, {tot['too_far']} too far)")
    return 0


def _on_message(msg, counts: Counts, bar) -> None:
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


def _run_workers(cfg, cfg_dict, checkpoint, work, pending, features, counts, n_done, total, n_workers) -> None:
    from tqdm import tqdm

    ctx = mp.get_context(cfg.start_method)
    q = ctx.Queue()
    procs = []
    with warnings.catch_warnings():
        # Python 3.12 warns about fork() in any process with threads (here: idle ones started by the library
        # imports; the parent runs no torch op before forking). PyTorch's DataLoader forks its workers the
        # same way. --start_method=spawn avoids fork altogether (each worker then re-imports LeRobot, ~10 s).
        warnings.filterwarnings("ignore", message=".*use of fork\\(\\) may lead to deadlocks.*",
                                category=DeprecationWarning)
        for w in range(n_workers):
            mine = pending[w::n_workers]
            p = ctx.Process(target=_worker_main, name=f"telecatch-collect-{w}",
                            args=(cfg_dict, str(checkpoint), str(work.root), mine, features, q, os.getpid()),
                            daemon=True)
            p.start()
            procs.append(p)
    bar = tqdm(total=total, initial=n_done, desc=f"collect {cfg.hand} x{n_workers}", disable=not cfg.progress,
               file=sys.stderr, dynamic_ncols=True)
    try:
        while True:
            try:
                _on_message(q.get(timeout=0.5), counts, bar)
                continue
            except queue_mod.Empty:
                pass
            if not any(p.is_alive() for p in procs):
                break
        while True:  # drain what the workers sent just before exiting
            try:
                _on_message(q.get(timeout=0.2), counts, bar)
            except queue_mod.Empty:
                break
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
            p.join()
        bar.close()
    failed = [p.name for p in procs if p.exitcode != 0]
    if failed:
        raise RuntimeError(f"collect workers {failed} failed; finished episodes are kept: rerun with --resume")
    missing = [u.name for u in pending if not work.is_done(u)]
    if missing:
        raise RuntimeError(f"units {missing} did not finish; rerun with --resume")


def _write_metadata(cfg: CollectConfig, root: Path, checkpoint: Path, expert_meta: ExpertMeta, episodes: list[dict],
                    counts: Counts, wall_s: float) -> None:
    import lerobot

    from .card import render_card
    from .journal import atomic_write_bytes

    lines = "".join(json.dumps(e, sort_keys=True) + "\n" for e in episodes)
    atomic_write_bytes(root / EPISODES_META, lines.encode())
    catch = catch_config(cfg, cfg.objects[0])
    tasks = {}
    from lerobot_env_telecatch.objects import get_object
    for name in cfg.objects:
        tasks[name] = get_object(name).task
    n_val = n_val_episodes(cfg.episodes_per_object, cfg.val_fraction)
    collection = {
        "settings": {k: v for k, v in asdict(cfg).items() if k not in ("progress", "throttle_s", "overwrite", "resume",
                                                                        "keep_parts", "start_method", "num_nodes",
                                                                        "node_index", "work_dir")},
        "hand": cfg.hand, "objects": cfg.objects, "tasks": tasks, "fps": FPS,
        "split": {"column": "episode_split", "values": {"0": "train", "1": "val"},
                  "train_per_object": cfg.episodes_per_object - n_val, "val_per_object": n_val},
        "split_episodes": {name: [e["episode_index"] for e in episodes if e["split"] == name] for name in SPLITS},
        "quality": {"formula": "Q(tau) = 1[no_drop(tau) and ||p_T^obj - p_T^palm||_2 < delta]", "delta_m": cfg.delta,
                    "filter_enabled": not cfg.keep_all, "max_attempts_per_episode": cfg.max_attempts},
        "counts": {"per_object": counts.per, "total": counts.totals()},
        "env": {"catch_config": json.loads(json.dumps(asdict(catch), default=str)),
                "env_plugin": "lerobot_env_telecatch"},
        "expert": {"checkpoint": str(checkpoint), "sha256": file_sha256(checkpoint / "expert.safetensors"),
                   "hand": expert_meta.hand, "objects": expert_meta.objects,
                   "train_command": expert_meta.train.get("command"), "train_seed": expert_meta.train.get("seed"),
                   "iterations": expert_meta.train.get("iterations")},
        "software": {"lerobot": lerobot.__version__, "python": sys.version.split()[0]},
        "command": "telecatch collect " + " ".join(sys.argv[2:]) if sys.argv[1:2] == ["collect"] else None,
        "wall_s": round(wall_s, 1),
        "timing_s": {k: round(v, 3) for k, v in counts.timing.items()},
    }
    atomic_write_json(root / COLLECTION_META, collection)
    (root / "README.md").write_text(render_card(root, repo_id=cfg.repo_id))

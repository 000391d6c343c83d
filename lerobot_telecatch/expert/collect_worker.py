"""The work of one ``telecatch collect`` worker: fill episode slots with seeded expert rollouts that pass
Q(tau), journal each slot, and build each finished unit's shard; plus the pool of worker processes."""
from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
import time
import traceback
import warnings
from dataclasses import asdict

import numpy as np

from ..core.dataset_schema import SPLITS
from .collect_config import CollectConfig, make_env
from .journal import FRAME_KEYS, write_record
from .quality import quality_from_env_states
from .shards import Unit, WorkDir, build_shard, episode_seed

STACKED_KEYS = ("state", "environment_state", "point_cloud", "action")  # (T, ...) arrays; the others (T,)


def _jsonable(x):
    if isinstance(x, np.ndarray):
        return [float(v) for v in x.ravel()]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    return x


class EpisodeRecorder:
    """``on_step`` of ``run_expert_episode``: the frames of one rollout, as the journal stores them."""

    def __init__(self):
        self.buf: dict[str, list] = {k: [] for k in FRAME_KEYS}
        self.dropped: list[bool] = []

    def __call__(self, obs, action, reward, terminated, truncated, info) -> None:
        self.buf["state"].append(np.asarray(obs["agent_pos"], dtype=np.float32))
        self.buf["environment_state"].append(np.asarray(obs["environment_state"], dtype=np.float32))
        self.buf["point_cloud"].append(np.asarray(obs["point_cloud"], dtype=np.float32))
        self.buf["action"].append(np.asarray(action, dtype=np.float32))
        self.buf["reward"].append(np.float32(reward))
        self.buf["success"].append(bool(info["is_success"]))
        self.buf["done"].append(bool(terminated or truncated))
        self.dropped.append(bool(info["dropped"]))

    def frames(self) -> dict[str, np.ndarray]:
        return {k: np.stack(v) if k in STACKED_KEYS else np.asarray(v) for k, v in self.buf.items()}


def _slot_meta(cfg: CollectConfig, unit: Unit, slot: int, split: int) -> dict:
    return {"hand": cfg.hand, "object": unit.object, "object_index": unit.object_index, "slot": slot,
            "split": SPLITS[split]}


def _kept_meta(env, cfg: CollectConfig, unit: Unit, slot: int, split: int, attempt: dict, verdict, info) -> dict:
    launch = env.last_launch
    return {**_slot_meta(cfg, unit, slot, split), "attempt": attempt["attempt"], "seed": attempt["seed"],
            "launch_mode": cfg.launch_mode, "object_state": cfg.object_state, "task": env.task_description,
            "n_frames": attempt["n_frames"],
            "success": bool(info["is_success"]), "q_accepted": verdict.accepted, "dropped": verdict.dropped,
            "final_object_palm_distance": verdict.final_distance, "delta": cfg.delta,
            "launch": {k: _jsonable(getattr(launch, k)) for k in ("pos", "quat", "lin_vel", "ang_vel", "landing")},
            "randomization": {k: _jsonable(v) for k, v in asdict(env.episode_params).items()}}


def rollout_slot(env, expert, cfg: CollectConfig, unit: Unit, slot: int, split: int) -> tuple[dict, dict | None]:
    """Fill one episode slot: seeded attempts until one passes Q(tau). Returns (meta, frames or None)."""
    from .evaluate import run_expert_episode

    trained = list(expert.meta.objects)
    expert_slot = trained.index(unit.object) if unit.object in trained else -1
    attempts = []
    for attempt in range(cfg.max_attempts):
        seed = episode_seed(cfg.seed, unit.object, slot, attempt)
        recorder = EpisodeRecorder()
        info = run_expert_episode(env, expert, expert_slot, len(trained), seed, recorder)
        verdict = quality_from_env_states(recorder.dropped, env.environment_state(), cfg.delta)
        attempts.append({"attempt": attempt, "seed": seed, "n_frames": len(recorder.dropped),
                         "success": bool(info["is_success"]), **verdict.as_dict()})
        if verdict.accepted or cfg.keep_all:
            kept = _kept_meta(env, cfg, unit, slot, split, attempts[-1], verdict, info)
            return {**kept, "attempts": attempts}, recorder.frames()
    return {**_slot_meta(cfg, unit, slot, split), "attempt": None, "n_frames": 0, "q_accepted": False,
            "attempts": attempts}, None


def slot_summary(meta: dict) -> dict:
    """What the counts need of one slot's journal metadata."""
    reasons = [a["reason"] for a in meta["attempts"]]
    filled = meta.get("attempt") is not None
    return {"object": meta["object"], "filled": filled, "split": meta["split"],
            "n_frames": meta.get("n_frames", 0), "q_passed": sum(bool(a["accepted"]) for a in meta["attempts"]),
            # the kept attempt is not a discard (even with keep_all, where it may fail Q)
            "discarded": [r for i, r in enumerate(reasons) if not (filled and i == meta["attempt"])]}


def _fill_unit(cfg: CollectConfig, work: WorkDir, unit: Unit, expert, envs: dict, emit, timing: dict,
               parent_pid: int | None) -> None:
    """Roll out and journal every slot of ``unit`` not journaled yet."""
    done = set(work.journaled_slots(unit))
    for slot in (s for s in unit.slots if s not in done):
        if parent_pid is not None and os.getppid() != parent_pid:
            os._exit(1)  # the collector is gone: stop (everything finished is journaled)
        if unit.object not in envs:
            envs[unit.object] = make_env(cfg, unit.object)
        t0 = time.perf_counter()
        meta, frames = rollout_slot(envs[unit.object], expert, cfg, unit, slot, SPLITS.index(unit.split))
        t1 = time.perf_counter()
        write_record(work.record_path(unit, slot), meta, frames)
        timing["rollout_s"] += t1 - t0
        timing["journal_s"] += time.perf_counter() - t1
        emit(("slot", slot_summary(meta)))
        if cfg.throttle_s > 0:
            time.sleep(cfg.throttle_s)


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
    for unit in (u for u in units if not work.is_done(u)):
        _fill_unit(cfg, work, unit, expert, envs, emit, timing, parent_pid)
        t0 = time.perf_counter()
        build_shard(work, unit, cfg.repo_id, features, robot_type=cfg.hand)
        timing["shard_s"] += time.perf_counter() - t0
        emit(("unit", unit.name))
    for env in envs.values():
        env.close()
    emit(("timing", timing))


# ---------------------------------------------------------------------------------------------- the pool
def _die_with_parent() -> None:
    """Linux: get SIGKILLed when the parent dies (a killed collector leaves no orphan workers)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:  # noqa: BLE001
        pass


def _worker_main(cfg_dict, checkpoint, work_root, units, features, q, parent_pid) -> None:
    _die_with_parent()
    try:
        collect_units(cfg_dict, checkpoint, work_root, units, features, q.put, parent_pid)
    except BaseException:  # noqa: BLE001
        q.put(("error", traceback.format_exc()))
        raise


def _start_workers(cfg: CollectConfig, checkpoint: str, work: WorkDir, pending: list[Unit], features: dict,
                   n_workers: int):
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
            p = ctx.Process(target=_worker_main, name=f"telecatch-collect-{w}", daemon=True,
                            args=(asdict(cfg), checkpoint, str(work.root), pending[w::n_workers], features, q,
                                  os.getpid()))
            p.start()
            procs.append(p)
    return q, procs


def _pump(q, procs, on_message) -> None:
    """Hand every worker message to ``on_message`` until all workers have exited and the queue is empty."""
    while True:
        try:
            on_message(q.get(timeout=0.5))
            continue
        except queue_mod.Empty:
            pass
        if not any(p.is_alive() for p in procs):
            break
    while True:  # drain what the workers sent just before exiting
        try:
            on_message(q.get(timeout=0.2))
        except queue_mod.Empty:
            break


def run_workers(cfg: CollectConfig, checkpoint: str, work: WorkDir, pending: list[Unit], features: dict,
                n_workers: int, on_message) -> None:
    """``collect_units`` in ``n_workers`` processes (units dealt round-robin), messages to ``on_message``."""
    q, procs = _start_workers(cfg, checkpoint, work, pending, features, n_workers)
    try:
        _pump(q, procs, on_message)
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
            p.join()
    failed = [p.name for p in procs if p.exitcode != 0]
    if failed:
        raise RuntimeError(f"collect workers {failed} failed; finished episodes are kept: rerun with --resume")
    missing = [u.name for u in pending if not work.is_done(u)]
    if missing:
        raise RuntimeError(f"units {missing} did not finish; rerun with --resume")

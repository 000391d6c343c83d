"""The policy (with its DAIM hook) in a process of its own, for a pipelined 60 Hz loop.

One chunk of DP-U3R is ~9-14 ms on one core of this CPU, the sim + 1300-point cloud + operator another
~3-4 ms: together more than a 16.7 ms tick. With the policy in a second process the two run on two
cores at once: while the sim executes tick t's action, the worker plans on tick t's observation, and
that plan drives tick t + 1 (``policies.runtime.LookaheadPlan``). A process, not a thread: a batch-1 forward
is mostly Python dispatch, which a thread would serialise with the sim loop on the GIL.

    worker = PolicyWorker(policy_path, DAIMConfig(mixer="daim"), n_ahead=4)
    worker.reset(seed)            # policy.reset() + torch seed (same actions as eval-teleop's episode)
    actions, alpha = worker.plan(obs)     # synchronous: (n_ahead, A) for the observation's tick and after
    worker.submit(obs); ...; worker.ready(); actions, alpha = worker.collect()   # asynchronous
    worker.close()

Messages over a ``multiprocessing.Pipe`` (spawn context, so the parent's torch/MuJoCo state is not
forked): ("reset", seed), ("plan", obs dict of numpy arrays), ("close",). Replies: ("ok", payload) or
("error", traceback text), re-raised in the parent as ``PolicyWorkerError``.
"""
from __future__ import annotations

import contextlib
import dataclasses
import gc
import multiprocessing as mp
import os
import time
import traceback

import numpy as np

from ..core.daim_config import DAIMConfig


class PolicyWorkerError(RuntimeError):
    """The worker process failed; the message carries its traceback."""


@dataclasses.dataclass
class PolicyInfo:
    needs_point_cloud: bool
    n_action_steps: int


def settle_for_real_time(cores: set[int] | None = None) -> None:
    """After loading, before a real-time loop: keep this process on ``cores`` (no migrations between
    ticks) and move every object alive now out of the garbage collector's reach (``gc.freeze``), so a
    full collection of the torch / LeRobot heap cannot stall a tick."""
    if cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cores)
    gc.collect()
    gc.freeze()


@contextlib.contextmanager
def real_time_section(cores: set[int] | None = None):
    """``settle_for_real_time`` for the duration of a block; the affinity and the GC are restored after."""
    before = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    settle_for_real_time(cores)
    try:
        yield
    finally:
        gc.unfreeze()
        if cores and before is not None:
            os.sched_setaffinity(0, before)


def _serve(conn, policy_path: str, daim_fields: dict, device: str, torch_threads: int,
           cores: set[int] | None, n_ahead: int) -> None:
    try:
        from ..policies.runtime import load_policy, plan_ahead, set_torch_threads, start_episode

        set_torch_threads(torch_threads)
        from .denoise_hook import attach_daim

        lp = load_policy(policy_path, device, n_action_steps=n_ahead)
        handle = attach_daim(lp.policy, DAIMConfig(**daim_fields), preprocessor=lp.preprocessor)
        settle_for_real_time(cores)
        conn.send(("ok", PolicyInfo(lp.needs_point_cloud, lp.policy.config.n_action_steps)))
    except Exception:  # noqa: BLE001  (reported to the parent, which raises)
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        try:
            if msg[0] == "close":
                conn.send(("ok", None))
                return
            if msg[0] == "reset":
                start_episode(lp, int(msg[1]))
                conn.send(("ok", None))
            elif msg[0] == "plan":
                start = time.perf_counter()
                actions = plan_ahead(lp, msg[1], n_ahead)
                alpha = float(handle.last_alpha[0]) if handle.last_alpha is not None else 0.0
                conn.send(("ok", (actions, alpha, time.perf_counter() - start)))
            else:
                conn.send(("error", f"unknown message {msg[0]!r}"))
        except Exception:  # noqa: BLE001
            conn.send(("error", traceback.format_exc()))


class PolicyWorker:
    """A LeRobot diffusion-family checkpoint with a DAIM mixer, served by a child process."""

    def __init__(self, policy_path: str, daim: DAIMConfig | None = None, device: str = "cpu",
                 torch_threads: int = 1, cores: set[int] | None = None, start_timeout_s: float = 120.0,
                 n_ahead: int = 2):
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        daim_fields = dataclasses.asdict(daim or DAIMConfig())
        self._proc = ctx.Process(target=_serve, name="telecatch-policy-worker", daemon=True,
                                 args=(child, str(policy_path), daim_fields, device, torch_threads, cores,
                                       int(n_ahead)))
        self._proc.start()
        child.close()
        self._in_flight = False
        self.plan_s: list[float] = []  # the worker's own time for each plan (preprocess, chunk, postprocess)
        if not self._conn.poll(start_timeout_s):
            self.close()
            raise PolicyWorkerError(f"the policy worker did not load {policy_path} within {start_timeout_s:.0f} s")
        self.info: PolicyInfo = self._reply()

    def _reply(self):
        try:
            status, payload = self._conn.recv()
        except EOFError as err:
            raise PolicyWorkerError("the policy worker exited unexpectedly") from err
        if status != "ok":
            raise PolicyWorkerError(f"policy worker failed:\n{payload}")
        return payload

    @property
    def in_flight(self) -> bool:
        return self._in_flight

    def ready(self, timeout_s: float = 0.0) -> bool:
        """A plan is in flight and its reply has arrived, or arrives within ``timeout_s`` (then ``collect``
        does not block)."""
        return self._in_flight and self._conn.poll(timeout_s)

    def reset(self, seed: int) -> None:
        self.drain()
        self._conn.send(("reset", int(seed)))
        self._reply()

    def submit(self, obs: dict) -> None:
        if self._in_flight:
            raise PolicyWorkerError("submit() while a plan is in flight: collect() it first")
        self._conn.send(("plan", {k: np.asarray(v) for k, v in obs.items()}))
        self._in_flight = True

    def collect(self) -> tuple[np.ndarray, float]:
        """((n_ahead, A) actions from the observation's tick on, the DAIM weight of the last step)."""
        if not self._in_flight:
            raise PolicyWorkerError("collect() with no plan in flight")
        self._in_flight = False
        actions, alpha, plan_s = self._reply()
        self.plan_s.append(plan_s)
        return actions, alpha

    def plan(self, obs: dict) -> tuple[np.ndarray, float]:
        self.submit(obs)
        return self.collect()

    def drain(self) -> None:
        """Wait for and drop a plan still in flight (end of an episode)."""
        if self._in_flight:
            self.collect()

    def close(self) -> None:
        if self._proc.is_alive():
            try:
                self.drain()
                self._conn.send(("close",))
                if self._conn.poll(5.0):
                    self._conn.recv()
            except (OSError, EOFError, PolicyWorkerError):
                pass
            self._proc.join(timeout=5.0)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(timeout=5.0)
        self._conn.close()

    def __enter__(self) -> "PolicyWorker":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

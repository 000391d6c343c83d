"""``telecatch teleop``: the live loop at 60 Hz real time - sim + teleoperator + policy + DAIM.

Each tick: read the teleoperator (the env wrapper polls the UDP glove / replay / synthetic operator),
run the policy with DAIM in its denoising loop (or, without a policy, execute the reference), step the
sim, sleep to the next deadline. Per frame it logs x_ref, the executed action, alpha and the glove
validity (``frames.jsonl``), counts missed deadlines, and can record the episodes as a LeRobotDataset of
shared-autonomy demonstrations (the reference is stored as ``teleop.action``, never ``observation.*``).
"""
from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .schedule import DAIMConfig

_log = logging.getLogger(__name__)


@dataclass
class TeleopConfig:
    hand: str = "shadow"
    object: str = "ball"
    launch_mode: str = "throw"
    operator: str = "udp"            # udp[:PORT], replay:PATH, or a synthetic profile (novice/expert/ideal)
    operator_seed: int = 0
    policy_path: str | None = None   # a LeRobot diffusion-family checkpoint; None = teleoperation only
    mixer: str = "daim"
    beta_v: float = 10.0
    beta_w: float = 0.1
    n_action_steps: int | None = None
    episodes: int = 1
    episode_length: int = 50
    seed: int = 0
    fps: float = 60.0
    realtime: bool = True            # sleep to each deadline (False: as fast as possible)
    viewer: bool = False             # mujoco.viewer passive window (needs a display)
    record_repo_id: str | None = None  # e.g. "local/telecatch_shared_autonomy": write a LeRobotDataset
    record_root: str | None = None
    out: str = "outputs/teleop"


def dataset_features(env) -> dict:
    base = env.unwrapped
    n_act, n_state = base.n_actions, len(base.state_names)
    return {
        "observation.state": {"dtype": "float32", "shape": (n_state,), "names": base.state_names},
        "observation.environment_state": {"dtype": "float32", "shape": (31,), "names": None},
        "action": {"dtype": "float32", "shape": (n_act,), "names": base.action_names},
        "teleop.action": {"dtype": "float32", "shape": (n_act,), "names": base.action_names},
        "teleop.valid": {"dtype": "float32", "shape": (1,), "names": None},
        "daim.alpha": {"dtype": "float32", "shape": (1,), "names": None},
    }


class DeadlineClock:
    """Fixed-rate ticks on the monotonic clock; counts ticks whose work overran the period."""

    def __init__(self, fps: float, realtime: bool = True, clock=time.monotonic, sleep=time.sleep):
        self.period, self.realtime, self.clock, self.sleep = 1.0 / fps, realtime, clock, sleep
        self.next = None
        self.ticks = 0
        self.missed = 0

    def wait(self) -> None:
        now = self.clock()
        if self.next is None:
            self.next = now + self.period
            self.ticks += 1
            return
        if now > self.next:
            self.missed += 1
            self.next = now + self.period  # do not try to catch up: the next tick starts now
        else:
            if self.realtime:
                self.sleep(self.next - now)
            self.next += self.period
        self.ticks += 1

    @property
    def missed_fraction(self) -> float:
        return self.missed / max(self.ticks - 1, 1)


def run(cfg: TeleopConfig) -> int:
    logging.basicConfig(level=logging.INFO)
    from lerobot_env_telecatch.operator_wrapper import make_teleop_env

    from .denoise_hook import attach_daim
    from .eval_teleop import load_policy, policy_step

    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    lp = load_policy("policy", cfg.policy_path, n_action_steps=cfg.n_action_steps) if cfg.policy_path else None
    handle = None
    if lp is not None:
        handle = attach_daim(lp.policy, DAIMConfig(mixer=cfg.mixer, beta_v=cfg.beta_v, beta_w=cfg.beta_w),
                             preprocessor=lp.preprocessor)
    env = make_teleop_env(operator=cfg.operator, operator_seed=cfg.operator_seed, operator_drives=lp is None,
                          hand=cfg.hand, object=cfg.object, launch_mode=cfg.launch_mode,
                          episode_steps=cfg.episode_length, point_cloud=bool(lp and lp.needs_point_cloud),
                          render_mode=None)
    dataset = None
    if cfg.record_repo_id:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset

        dataset = LeRobotDataset.create(cfg.record_repo_id, fps=int(cfg.fps), features=dataset_features(env),
                                        root=cfg.record_root, robot_type=f"telecatch_{cfg.hand}", use_videos=False)
    viewer = None
    if cfg.viewer:
        import mujoco.viewer

        viewer = mujoco.viewer.launch_passive(env.unwrapped.model, env.unwrapped.data)
    clock = DeadlineClock(cfg.fps, cfg.realtime)
    log = (out / "frames.jsonl").open("w")
    summary = {"episodes": [], "fps": cfg.fps}
    try:
        for ep in range(cfg.episodes):
            obs, _ = env.reset(seed=cfg.seed + ep)
            if lp is not None:
                lp.policy.reset()
            done, t, info = False, 0, {}
            while not done:
                clock.wait()
                ref, valid = obs["teleop_action"].copy(), float(obs["teleop_valid"][0])
                action = ref if lp is None else policy_step(lp, obs)
                alpha = 1.0 if lp is None else (float(handle.last_alpha[0]) if handle.last_alpha is not None else 0.0)
                executed = ref if (lp is None and valid) else np.asarray(action, np.float32)
                if dataset is not None:
                    dataset.add_frame({"observation.state": obs["agent_pos"],
                                       "observation.environment_state": obs["environment_state"],
                                       "action": executed.astype(np.float32), "teleop.action": ref,
                                       "teleop.valid": np.array([valid], np.float32),
                                       "daim.alpha": np.array([alpha], np.float32),
                                       "task": env.unwrapped.task_description})
                obs, _, terminated, truncated, info = env.step(action)
                log.write(json.dumps({"episode": ep, "t": t, "x_ref": np.round(ref, 4).tolist(),
                                      "action": np.round(executed, 4).tolist(), "alpha": alpha,
                                      "teleop_valid": valid}) + "\n")
                if viewer is not None:
                    viewer.sync()
                t += 1
                done = terminated or truncated
            summary["episodes"].append({"seed": cfg.seed + ep, "success": bool(info.get("is_success")), "steps": t})
            if dataset is not None:
                dataset.save_episode()
    finally:
        log.close()
        if dataset is not None:
            dataset.finalize()
        if viewer is not None:
            viewer.close()
        env.close()
    summary.update(ticks=clock.ticks, missed_deadlines=clock.missed, missed_fraction=clock.missed_fraction)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))
    return 0

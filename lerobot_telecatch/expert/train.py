"""``telecatch train-rl``: PPO (rsl-rl) on the vectorised catching env.

Trains in chunks of ``eval_every`` iterations; after each chunk it saves an rsl-rl checkpoint
(``model_<it>.pt``, resumable with ``--resume``), exports the deterministic actor to
``<out>/expert`` (safetensors + JSON) and evaluates it on ``eval_episodes`` seeded episodes per object
(logged to tensorboard as ``eval/success/<object>`` and to ``eval.jsonl``). Stops early once every
object reaches ``target_success``.
"""
from __future__ import annotations

import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import torch
from rsl_rl.runners import OnPolicyRunner
from tqdm import tqdm

from lerobot_env_telecatch.config import headless_config
from lerobot_env_telecatch.objects import TRAIN_OBJECTS

from .checkpoint import ExpertMeta, ExpertPolicy, export_actor
from .curves import export_curves
from .distributed import process_group_from_env, resolve_device
from .evaluate import evaluate_expert
from .ppo_config import PPOConfig
from .vec_env import CatchVecEnv, VecEnvConfig


@dataclass
class TrainRLConfig:
    hand: str = "shadow"
    objects: list[str] = field(default_factory=lambda: list(TRAIN_OBJECTS))
    num_envs: int = 64
    iterations: int = 1500
    eval_every: int = 50
    eval_episodes: int = 20
    target_success: float = 0.95
    seed: int = 22
    launch_mode: str = "throw"
    reward_scale: float = 0.1
    out: str = "runs/expert_shadow"
    resume: str | None = None        # an rsl-rl model_<it>.pt to continue from
    torch_threads: int = 1
    device: str = "cpu"              # cpu | cuda | auto; under torchrun: cuda:<LOCAL_RANK> (expert/distributed.py)
    ppo: PPOConfig = field(default_factory=PPOConfig)


def _latest_checkpoint(folder: Path) -> Path | None:
    found = sorted(folder.glob("model_*.pt"), key=lambda p: int(p.stem.split("_")[1]))
    return found[-1] if found else None


def run(cfg: TrainRLConfig) -> int:
    torch.set_num_threads(cfg.torch_threads)
    torch.manual_seed(cfg.seed)
    group = process_group_from_env()
    device = resolve_device(cfg.device, group)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    if group.is_main:
        (out / "train_config.json").write_text(json.dumps(asdict(cfg), indent=2, default=str))
    catch = headless_config(cfg.launch_mode)
    env = CatchVecEnv(VecEnvConfig(num_envs=cfg.num_envs, hand=cfg.hand, objects=tuple(cfg.objects),
                                   seed=group.env_seed(cfg.seed), reward_scale=cfg.reward_scale, catch=catch))
    runner = OnPolicyRunner(env, cfg.ppo.to_rsl_rl(), log_dir=str(out) if group.is_main else None, device=device)
    resume = Path(cfg.resume) if cfg.resume else None
    if resume is not None and resume.is_dir():
        resume = _latest_checkpoint(resume)
    if resume is not None:
        runner.load(str(resume))
        print(f"resumed from {resume} at iteration {runner.current_learning_iteration}")
    start_wall = time.time()
    done_iters = 0
    history = []
    bar = tqdm(total=cfg.iterations, desc=f"train-rl {cfg.hand}", file=sys.stderr)
    while done_iters < cfg.iterations:
        chunk = min(cfg.eval_every, cfg.iterations - done_iters)
        runner.learn(chunk, init_at_random_ep_len=(done_iters == 0 and resume is None))
        runner.current_learning_iteration += 1
        done_iters += chunk
        bar.update(chunk)
        stop = False
        if group.is_main:  # rank 0 evaluates and exports; the others wait for its verdict
            meta, stop = _evaluate_and_export(cfg, runner, env, catch, out, start_wall, history, bar)
        if group.world_size > 1:
            stop = broadcast_flag(stop, device)
        if stop:
            break
    bar.close()
    if not group.is_main:
        return 0
    meta.train["wall_s"] = round(time.time() - start_wall, 1)
    (out / "expert" / "expert.json").write_text(meta.to_json())
    export_curves(out, out / "expert")  # the reward-term curves travel with the exported expert
    return 0


def _evaluate_and_export(cfg: TrainRLConfig, runner, env, catch, out: Path, start_wall: float, history: list,
                         bar) -> tuple[ExpertMeta, bool]:
    """Export the current actor, evaluate it per object, log; returns (meta, target reached)."""
    meta = ExpertMeta(hand=cfg.hand, objects=list(cfg.objects), obs_dim=env.obs_dim, num_actions=env.num_actions,
                      hidden_dims=list(cfg.ppo.actor_hidden_dims), activation=cfg.ppo.activation,
                      distribution=cfg.ppo.distribution,
                      train={"command": "telecatch train-rl " + " ".join(sys.argv[2:]), "config": asdict(cfg),
                             "seed": cfg.seed, "iterations": runner.current_learning_iteration,
                             "env_steps": runner.current_learning_iteration * cfg.num_envs * cfg.ppo.num_steps_per_env,
                             "wall_s": round(time.time() - start_wall, 1)})
    export_actor(runner.alg.get_policy(), meta, out / "expert")
    rates = evaluate_expert(ExpertPolicy.load(out / "expert"), list(cfg.objects), cfg.eval_episodes, seed=1,
                            catch=catch, progress=False)
    record = {"iteration": runner.current_learning_iteration, "wall_s": round(time.time() - start_wall, 1),
              **{name: r.rate for name, r in rates.items()}}
    history.append(record)
    with open(out / "eval.jsonl", "a") as f:
        f.write(json.dumps(record) + "\n")
    _log_eval(out, record, cfg.objects)
    worst = min(r.rate for r in rates.values())
    bar.set_postfix(min_success=f"{worst:.2f}", mean=f"{sum(r.rate for r in rates.values()) / len(rates):.2f}")
    if worst >= cfg.target_success:
        print(f"target reached: every object >= {cfg.target_success:.0%} on {cfg.eval_episodes} episodes")
        return meta, True
    return meta, False


def broadcast_flag(flag: bool, device: str) -> bool:
    """Rank 0's ``flag`` on every rank (so all of them stop at the same iteration)."""
    value = torch.tensor([1.0 if flag else 0.0], device=device)
    torch.distributed.broadcast(value, src=0)
    return bool(value.item() > 0.5)


def _log_eval(out: Path, record: dict, objects) -> None:
    from torch.utils.tensorboard import SummaryWriter

    with SummaryWriter(log_dir=str(out / "eval")) as writer:
        for name in objects:
            writer.add_scalar(f"eval/success/{name}", record[name], record["iteration"])
        writer.add_scalar("eval/success/mean", sum(record[n] for n in objects) / len(objects), record["iteration"])

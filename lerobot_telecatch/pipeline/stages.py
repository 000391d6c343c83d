"""The pipeline's stages, one function each: ``(cfg, hand, folder, ...) -> outputs`` (paths and
results, JSON-able). Each stage calls the project's own command (collect, eval-mse, eval-teleop) or
LeRobot's real ``lerobot-train`` CLI in a subprocess, so the pipeline runs exactly what a user would.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

from ..core.defaults import default_checkpoint
from ..core.resources import config_path, resolve_policy_path, shipped_policy_names
from .config import PipelineConfig
from .train_log import last_progress, parse_train_log, write_curves

POLICY_LABELS = {"dp_u3r": "DP-U3R", "dp3": "DP3", "diffusion": "DP"}
SHIPPED_LABEL = "DP-U3R (shipped)"   # the rows of the policy shipped for the hand (evaluate.shipped_policy)


def policy_label(name: str) -> str:
    return POLICY_LABELS.get(name, name)


def shipped_policies(cfg: PipelineConfig, hand: str) -> dict[str, str]:
    """{"DP-U3R (shipped)": folder} when ``evaluate.shipped_policy`` is on and a DP-U3R ships for ``hand``
    (the hand's default policy, ``core.defaults``)."""
    name = default_checkpoint(hand, "policy")
    if not cfg.evaluate.shipped_policy or name not in shipped_policy_names():
        return {}
    return {SHIPPED_LABEL: str(resolve_policy_path(name))}


def dataset_repo_id(cfg: PipelineConfig, hand: str) -> str:
    return f"local/telecatch_{cfg.preset}_{hand}"


def console_script(name: str) -> str:
    """The console script installed beside this interpreter (the venv's), else the one on PATH."""
    here = Path(sys.executable).with_name(name)
    found = str(here) if here.exists() else shutil.which(name)
    if not found:
        raise FileNotFoundError(f"`{name}` is not installed in this environment (pip install lerobot)")
    return found


# ---- stage 1: collect ------------------------------------------------------------------------------

def collect(cfg: PipelineConfig, hand: str, folder: Path) -> dict:
    from ..daim.eval_teleop import resolve_objects
    from ..expert.collect import CollectConfig
    from ..expert.collect import run as run_collect

    root = folder / "dataset"
    ccfg = CollectConfig(root=str(root), repo_id=dataset_repo_id(cfg, hand), hand=hand,
                         objects=resolve_objects(cfg.collect.objects), seed=cfg.collect.seed,
                         episodes_per_object=cfg.collect.episodes_per_object, workers=cfg.collect.workers,
                         launch_mode=cfg.collect.launch_mode, object_state=cfg.collect.object_state,
                         progress=cfg.progress)
    parts = Path(f"{root}.parts")
    try:  # an interrupted collection with the same settings resumes; anything else starts again
        run_collect(replace(ccfg, resume=parts.exists(), overwrite=not parts.exists()))
    except ValueError as err:
        if "different settings" not in str(err):
            raise
        run_collect(replace(ccfg, overwrite=True))
    info = json.loads((root / "meta" / "info.json").read_text())
    return {"root": str(root), "repo_id": ccfg.repo_id, "episodes": info["total_episodes"],
            "frames": info["total_frames"], "splits": info.get("splits", {})}


def train_episodes(dataset_root: str | Path) -> list[int]:
    """The train split's episode indices, from ``meta/info.json`` ``splits`` ("0:500")."""
    info = json.loads((Path(dataset_root) / "meta" / "info.json").read_text())
    split = info.get("splits", {}).get("train")
    if not split:
        raise ValueError(f"{dataset_root}/meta/info.json has no 'splits.train'; collect it with `telecatch collect`")
    start, stop = (int(x) for x in split.split(":"))
    return list(range(start, stop))


# ---- stage 2: train (lerobot-train) ----------------------------------------------------------------

def lerobot_train_args(cfg: PipelineConfig, policy: str, dataset: dict, out_dir: Path) -> list[str]:
    t = cfg.train
    config_file = config_path(Path(t.config_dir) / f"{policy}.json")  # explicit/working-dir, else shipped
    if not config_file.exists():
        raise FileNotFoundError(f"train.policies: no config {config_file} for policy {policy!r}")
    episodes = "[" + ",".join(map(str, train_episodes(dataset["root"]))) + "]"
    return [console_script("lerobot-train"), f"--config_path={config_file}",
            f"--dataset.repo_id={dataset['repo_id']}", f"--dataset.root={dataset['root']}",
            f"--dataset.episodes={episodes}", f"--output_dir={out_dir}", f"--steps={t.steps}",
            f"--batch_size={t.batch_size}", f"--num_workers={t.num_workers}", f"--save_freq={t.save_freq}",
            f"--log_freq={t.log_freq}", f"--seed={t.seed}", f"--job_name=telecatch_{policy}"]


def resume_args(out_dir: Path) -> list[str] | None:
    """``lerobot-train --resume`` from the last checkpoint of an interrupted run, if it has one."""
    config = out_dir / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
    if not config.exists():
        return None
    return [console_script("lerobot-train"), f"--config_path={config}", "--resume=true"]


def run_logged(args: list[str], log_path: Path, on_progress=None) -> None:
    """Run ``args``; everything it prints goes to ``log_path`` (appended); ``on_progress(done, total)``
    follows its tqdm bar. Raises with the log's tail when it fails."""
    with open(log_path, "ab") as log:
        log.write(("\n$ " + " ".join(args) + "\n").encode())
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        tail = ""
        for chunk in iter(lambda: proc.stdout.read1(4096), b""):
            log.write(chunk)
            log.flush()
            tail = (tail + chunk.decode(errors="replace"))[-4000:]
            progress = last_progress(tail)
            if progress and on_progress:
                on_progress(*progress)
        code = proc.wait()
    if code:
        raise RuntimeError(f"`{Path(args[0]).name}` failed (exit {code}); last output:\n{tail[-2000:]}\n"
                           f"full log: {log_path}")


def train(cfg: PipelineConfig, hand: str, folder: Path, dataset: dict, on_progress=None) -> dict:
    outputs = {}
    for policy in cfg.train.policies:
        out_dir = folder / "train" / policy
        log_path = folder / "train" / f"{policy}.log"
        final = out_dir / "checkpoints" / f"{cfg.train.steps:06d}" / "pretrained_model"
        if not final.exists():
            args = resume_args(out_dir)
            if args is None:
                shutil.rmtree(out_dir, ignore_errors=True)  # lerobot-train refuses an existing output_dir
                args = lerobot_train_args(cfg, policy, dataset, out_dir)
            log_path.parent.mkdir(parents=True, exist_ok=True)
            run_logged(args, log_path, on_progress=lambda d, t, p=policy: on_progress and on_progress(p, d, t))
        rows = parse_train_log(log_path.read_text(errors="replace"))
        curves = write_curves(rows, folder / "train" / f"{policy}_curves.csv", out_dir / "tensorboard")
        outputs[policy] = {"path": str(final), "curves": str(curves), "log": str(log_path)}
    return outputs


# ---- stage 3: Table 2 (eval-mse) -------------------------------------------------------------------

def table2(cfg: PipelineConfig, hand: str, folder: Path, dataset: dict, trained: dict) -> dict:
    from ..policies.eval_mse import EvalMSEConfig
    from ..policies.eval_mse import run as run_mse

    out = folder / "table2"
    run_mse(EvalMSEConfig(policy_paths=[t["path"] for t in trained.values()], dataset_root=dataset["root"],
                          dataset_repo_id=dataset["repo_id"], seed=cfg.evaluate.seed,
                          max_samples_per_object=cfg.evaluate.mse_samples_per_object, out_dir=str(out)))
    return {"json": str(out / "mse.json"), "md": str(out / "mse.md")}


# ---- stage 4: teleoperation tables (eval-teleop) ---------------------------------------------------

def eval_objects(cfg: PipelineConfig) -> list[str]:
    from ..daim.eval_teleop import resolve_objects

    return resolve_objects(cfg.evaluate.objects or cfg.collect.objects)


def teleop_config(cfg: PipelineConfig, hand: str, operator: str, trained: dict, objects: list[str], out: Path,
                  sweeps: bool, intent: str | None = None):
    from ..daim.eval_teleop import EvalTeleopConfig

    e = cfg.evaluate
    return EvalTeleopConfig(hand=hand, objects=objects, trials=e.trials, seed=e.seed, operator=operator,
                            operator_seed=e.operator_seed, launch_mode=cfg.collect.launch_mode,
                            policies={**{policy_label(n): t["path"] for n, t in trained.items()},
                                      **shipped_policies(cfg, hand)}, mixers=list(e.mixers),
                            beta_v_sweep=list(e.beta_v_sweep) if sweeps else [],
                            beta_w_sweep=list(e.beta_w_sweep) if sweeps else [],
                            n_action_steps=e.n_action_steps, intent=intent, out=str(out), progress=cfg.progress)


def teleop(cfg: PipelineConfig, hand: str, folder: Path, trained: dict) -> dict:
    from ..daim.eval_teleop import resolve_objects
    from ..daim.eval_teleop import run as run_teleop

    outputs = {}
    for operator in cfg.evaluate.operators:
        runs = {"seen": (eval_objects(cfg), True, None)}
        if cfg.evaluate.unseen_objects:
            runs["unseen"] = (resolve_objects(cfg.evaluate.unseen_objects), False, None)
        if cfg.evaluate.intent:  # the intent benchmark: the same objects, the operator also pursues a goal
            runs["intent"] = (eval_objects(cfg), False, cfg.evaluate.intent)
        for split, (objects, sweeps, intent) in runs.items():
            out = folder / "teleop" / f"{operator}_{split}"
            run_teleop(teleop_config(cfg, hand, operator, trained, objects, out, sweeps, intent))
            outputs[f"{operator}_{split}"] = {"json": str(out / "results.json"), "md": str(out / "results.md"),
                                              "png": str(out / "results.png"), "pareto": str(out / "pareto.png")}
    return outputs


# ---- stage 5: videos --------------------------------------------------------------------------------

def videos(cfg: PipelineConfig, hand: str, folder: Path, trained: dict) -> dict:
    """Per object: the same env seed run by the operator alone (left) and by Tele-Catch (right)."""
    from ..core.daim_config import DAIMConfig
    from ..daim.denoise_hook import attach_daim
    from ..daim.eval_teleop import episode_seed, make_env, run_episode
    from ..policies.runtime import load_policy
    from ..viz.media import side_by_side, write_grid, write_video

    name = next(iter(trained))
    operator = cfg.videos.operator or cfg.evaluate.operators[0]
    lp = load_policy(trained[name]["path"], n_action_steps=cfg.evaluate.n_action_steps, name=policy_label(name))
    attach_daim(lp.policy, DAIMConfig(mixer="daim"), preprocessor=lp.preprocessor)
    ecfg = teleop_config(cfg, hand, operator, trained, eval_objects(cfg), folder, sweeps=False)
    outputs = []
    for oi, obj in enumerate(ecfg.objects[: cfg.videos.episodes]):
        seed = episode_seed(ecfg, oi, 0)
        pure_env = make_env(ecfg, obj, drives=True, point_cloud=False, render=True)
        catch_env = make_env(ecfg, obj, drives=False, point_cloud=lp.needs_point_cloud, render=True)
        pure = run_episode(pure_env, seed, None, record=True)
        catch = run_episode(catch_env, seed, lp, record=True)
        pure_env.close()
        catch_env.close()
        frames = side_by_side(pure["frames"], catch["frames"])
        video = write_video(folder / "videos" / f"{obj}_telepure_vs_telecatch.mp4", frames, fps=30)
        strip = write_grid(folder / "videos" / f"{obj}_telepure_vs_telecatch.png",  # one row per moment
                           [frames[i] for i in (len(frames) // 4, len(frames) // 2, len(frames) - 1)], columns=1)
        outputs.append({"object": obj, "seed": seed, "operator": operator, "video": str(video), "png": str(strip),
                        "tele_pure_success": pure["success"], "tele_catch_success": catch["success"]})
    return {"episodes": outputs, "policy": policy_label(name)}


# ---- point-cloud figure (for the report) -----------------------------------------------------------

def point_cloud_figure(hand: str, objects: list[str], path: Path, seed: int = 0) -> Path:
    """The 1300-point cloud of a few objects at launch and 15 control steps later (zero action)."""
    import numpy as np

    from lerobot_env_telecatch.catch_env import TelecatchEnv

    from ..viz.media import write_point_cloud_png

    clouds, titles = [], []
    for obj in objects:
        env = TelecatchEnv(hand=hand, object=obj, point_cloud=True, render_mode=None)
        obs, _ = env.reset(seed=seed)
        clouds.append(obs["point_cloud"])
        for _ in range(15):
            obs, *_ = env.step(np.zeros(env.n_actions))
        clouds.append(obs["point_cloud"])
        titles += [f"{obj}: launch", f"{obj}: +15 steps"]
        env.close()
    return write_point_cloud_png(path, clouds, titles)

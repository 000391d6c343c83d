"""``telecatch pipeline``: collect -> train -> Table 2 -> teleoperation tables -> videos -> report.

    telecatch pipeline                      # the demo preset (configs/pipeline/demo.json)
    telecatch pipeline --preset=paper       # configs/pipeline/paper.json (hours; a GPU for training)
    telecatch pipeline --force='[teleop]'   # re-run a finished stage (and the ones after it)

The presets ship in the package (``lerobot_telecatch/configs/pipeline``; the repository's ``configs``
links there); an unknown ``--preset`` names the shipped ones. Every stage's outputs go under ``out/<hand>/``; ``out/pipeline_state.json`` records the finished stages,
so a re-run (after an interruption, or with changed evaluation settings) does only what is missing.
"""
from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

from rich.console import Console

from . import report as rpt
from . import stages
from .config import STAGES, PipelineConfig
from .state import PipelineState, fingerprint

console = Console(stderr=True)


def stage_settings(cfg: PipelineConfig, stage: str, hand: str) -> dict:
    """The settings a stage's result depends on (its fingerprint), without progress flags."""
    settings = {"collect": asdict(cfg.collect), "train": asdict(cfg.train), "table2": asdict(cfg.evaluate),
                "teleop": asdict(cfg.evaluate), "videos": asdict(cfg.videos), "report": {}}[stage]
    return {"hand": hand, "preset": cfg.preset, "stage": stage, **settings}


class Runner:
    def __init__(self, cfg: PipelineConfig):
        self.cfg = cfg
        self.out = Path(cfg.out)
        self.state = PipelineState(self.out)
        self.forced = set(STAGES) if "all" in cfg.force else set(cfg.force)
        self.seconds: dict[str, float] = {}

    def stage(self, name: str, hand: str, upstream: str, fn) -> tuple[dict, str]:
        """Run ``fn()`` unless finished with the same fingerprint; returns (outputs, fingerprint)."""
        key = f"{hand}/{name}"
        fp = fingerprint(stage_settings(self.cfg, name, hand), upstream)
        if self.state.is_done(key, fp) and name not in self.forced:
            console.print(f"[dim]{key}: done earlier, skipped (--force='[{name}]' re-runs it)[/dim]")
            return self.state.outputs(key), fp
        if name in self.forced:  # a forced stage forces the ones after it through the fingerprint chain
            fp = fingerprint({"forced": time.time()}, fp)
        console.rule(f"[bold]{key}")
        t0 = time.perf_counter()
        outputs = fn()
        self.seconds[key] = time.perf_counter() - t0
        self.state.mark_done(key, fp, outputs, self.seconds[key])
        return outputs, fp

    def stops_after(self, name: str) -> bool:
        return self.cfg.stop_after == name

    def run_hand(self, hand: str) -> dict:
        cfg, folder = self.cfg, self.out / hand
        folder.mkdir(parents=True, exist_ok=True)
        results: dict = {}
        results["collect"], fp = self.stage("collect", hand, "", lambda: stages.collect(cfg, hand, folder))
        if self.stops_after("collect"):
            return results
        bar = _TrainBar(cfg.progress)
        results["train"], fp = self.stage("train", hand, fp, lambda: stages.train(
            cfg, hand, folder, results["collect"], on_progress=bar.update))
        bar.close()
        if self.stops_after("train"):
            return results
        fp_train = fp
        if cfg.evaluate.table2:
            results["table2"], _ = self.stage("table2", hand, fp_train, lambda: stages.table2(
                cfg, hand, folder, results["collect"], results["train"]))
        if self.stops_after("table2"):
            return results
        results["teleop"], _ = self.stage("teleop", hand, fp_train,
                                          lambda: stages.teleop(cfg, hand, folder, results["train"]))
        if self.stops_after("teleop"):
            return results
        if cfg.videos.episodes > 0:
            results["videos"], _ = self.stage("videos", hand, fp_train,
                                              lambda: stages.videos(cfg, hand, folder, results["train"]))
        return results

    def run(self) -> Path | None:
        per_hand = {hand: self.run_hand(hand) for hand in self.cfg.hands}
        if self.cfg.stop_after and self.cfg.stop_after != "report":
            return None
        console.rule("[bold]report")
        return write_report(self.cfg, per_hand, self.state)


class _TrainBar:
    """A tqdm bar that follows the ``lerobot-train`` subprocess (its own bar goes to the log file)."""

    def __init__(self, enabled: bool):
        self.enabled, self.bar, self.policy = enabled, None, None

    def update(self, policy: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        if self.bar is None or policy != self.policy:
            self.close()
            self.bar, self.policy = tqdm(total=total, desc=f"lerobot-train {policy}", unit="step"), policy
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def write_report(cfg: PipelineConfig, per_hand: dict, state: PipelineState) -> Path:
    out = Path(cfg.out)
    hands, figures = {}, {}
    for hand, res in per_hand.items():
        h = dict(res)
        h["collection"] = rpt.load_json(Path(res["collect"]["root"]) / "meta" / "telecatch_collection.json")
        h["teleop_results"] = {k: rpt.load_json(v["json"]) for k, v in res.get("teleop", {}).items()}
        h["mse"] = rpt.load_json(res.get("table2", {}).get("json"))
        hands[hand] = h
        figures[hand] = _figures(cfg, hand, res, out / hand / "figures")
    ctx = {"preset": cfg.preset, "out": str(out), "created": rpt.now(), "machine": rpt.machine_description(),
           "stage_seconds": {k: v.get("seconds", 0.0) for k, v in state.stages.items()},
           "train_steps": cfg.train.steps, "batch_size": cfg.train.batch_size, "hands": hands, "figures": figures}
    path = out / "report.md"
    path.write_text(rpt.render_report(ctx))
    console.print(f"[bold green]report: {path}")
    return path


def _figures(cfg: PipelineConfig, hand: str, res: dict, folder: Path) -> dict:
    from ..expert.checkpoint import shipped_expert_dir
    from ..expert.curves import CURVES_FILE

    figs = {"ppo": rpt.plot_ppo_curves(shipped_expert_dir(hand) / CURVES_FILE, folder / "ppo_reward_terms.png"),
            "policy": rpt.plot_policy_curves({n: Path(t["curves"]) for n, t in res.get("train", {}).items()},
                                             folder / "policy_losses.png"),
            "cloud": stages.point_cloud_figure(hand, stages.eval_objects(cfg)[:3], folder / "point_clouds.png")}
    return {k: str(v) for k, v in figs.items() if v}


def run(cfg: PipelineConfig) -> int:
    t0 = time.perf_counter()
    path = Runner(cfg).run()
    console.print(f"pipeline finished in {time.perf_counter() - t0:.0f} s" + (f"; open {path}" if path else ""))
    return 0

"""`telecatch pipeline`: presets, resumable state, the training-log parser, the report, and one real
end-to-end run at toy scale (real collection, the real `lerobot-train` CLI, real evaluation)."""
import json
from dataclasses import asdict
from pathlib import Path

import draccus
import pytest

from lerobot_telecatch.cli import expand_preset
from lerobot_telecatch.pipeline.config import PipelineConfig
from lerobot_telecatch.pipeline.report import gain_line, success_table
from lerobot_telecatch.pipeline.state import PipelineState, fingerprint
from lerobot_telecatch.pipeline.train_log import last_progress, parse_train_log

ROOT = Path(__file__).resolve().parents[1]


def test_demo_preset_file_equals_the_dataclass_defaults():
    saved = json.loads((ROOT / "configs/pipeline/demo.json").read_text())
    defaults = asdict(PipelineConfig())
    assert {k: defaults[k] for k in saved} == saved


def test_paper_preset_parses_and_overrides_apply():
    cfg = draccus.parse(PipelineConfig, args=expand_preset("pipeline", ["--preset=paper", "--train.steps=7"]))
    assert cfg.preset == "paper" and cfg.hands == ["shadow", "linker16"] and cfg.train.steps == 7
    assert cfg.collect.episodes_per_object == 6000 and cfg.evaluate.beta_v_sweep == [1, 10, 20]
    assert {"daim", "handover", "guarded"} <= set(cfg.evaluate.mixers)  # the paper's mixer and ours
    from lerobot_telecatch.core.daim_config import parse_mixer_spec
    chosen = parse_mixer_spec(next(m for m in cfg.evaluate.mixers if m.startswith("anchored")))  # session 12's
    assert (chosen.mixer, chosen.authority_rise_s, chosen.slip_margin_m) == ("anchored", 0.25, 0.02)
    with pytest.raises(SystemExit, match="unknown --preset='nope'.*demo.*paper"):
        expand_preset("pipeline", ["--preset=nope"])


def test_unknown_stage_names_are_rejected():
    with pytest.raises(ValueError, match=r"unknown stage\(s\) \['trian'\]"):
        PipelineConfig(force=["trian"])


def test_state_skips_only_unchanged_stages(tmp_path):
    state = PipelineState(tmp_path)
    fp = fingerprint({"steps": 10})
    assert not state.is_done("shadow/train", fp)
    state.mark_done("shadow/train", fp, {"path": "x"}, 1.0)
    again = PipelineState(tmp_path)  # read back from disk
    assert again.is_done("shadow/train", fp) and again.outputs("shadow/train") == {"path": "x"}
    assert not again.is_done("shadow/train", fingerprint({"steps": 11}))
    # a changed upstream stage changes every downstream fingerprint
    assert fingerprint({"a": 1}, upstream=fp) != fingerprint({"a": 1}, upstream=fingerprint({"steps": 11}))


def test_train_log_parser_reads_lerobot_lines_and_progress():
    text = ("Training:   5%|5  | 151/3000 [01:35<30:44,  1.54step/s]\rINFO 2026-12-13 ot_train.py:641 step:150 "
            "smpl:5K ep:96 epch:0.19 loss:1.162 grdn:1.062 lr:2.5e-05 updt_s:0.563 data_s:0.012 smp/s:56 "
            "loss_noise:1.014 loss_recon:0.148\nINFO step:1K smpl:32K loss:0.2 loss_noise:0.19\r")
    rows = parse_train_log(text)
    assert [r["step"] for r in rows] == [150, 1000]
    assert rows[0]["loss_recon"] == pytest.approx(0.148) and rows[0]["lr"] == pytest.approx(2.5e-5)
    assert rows[0]["smpl"] == 5000 and rows[1]["loss_noise"] == pytest.approx(0.19)
    assert last_progress(text) == (151, 3000) and last_progress("no bar") is None
    # from 1000 on LeRobot prints rounded steps ("1K"); the line spacing recovers them
    rounded = "\n".join(f"INFO step:{s} smpl:1K loss:0.5" for s in ("900", "950", "1K", "1K", "1K", "1.1K"))
    assert [r["step"] for r in parse_train_log(rounded)] == [900, 950, 1000, 1050, 1100, 1150]


def _rate(s, n):
    return {"successes": s, "trials": n, "rate": s / n, "ci95_low": 0.0, "ci95_high": 1.0}


def test_success_table_and_gain_line():
    res = {"methods": {"Tele-Pure": {"objects": {"ball": _rate(1, 4), "truck": _rate(2, 4)}, "mean": _rate(3, 8)},
                       "Tele-Catch(DP-U3R)": {"objects": {"ball": _rate(3, 4), "truck": _rate(4, 4)},
                                              "mean": _rate(7, 8)}}}
    table = success_table(res, {"Tele-Pure": {"ball": 20.0}})
    assert "| Tele-Pure | 25.0 | 50.0 | 37.5 [0.0, 100.0] (3/8) |" in table
    assert "| *paper: Tele-Pure* | 20.0 | - | 20.0 (paper, 1 objects shown) |" in table
    assert "**+50.0 points**" in gain_line(res, "DP-U3R") and gain_line(res, "DP3") is None


def test_pipeline_end_to_end_tiny_and_resumes(tmp_path, capsys):
    from lerobot_telecatch.cli import main

    out = tmp_path / "run"
    args = ["pipeline", f"--out={out}", "--collect.objects=[ball]", "--collect.episodes_per_object=6",
            "--collect.workers=1", "--train.steps=6", "--train.save_freq=6", "--train.log_freq=2",
            "--train.num_workers=0", "--evaluate.trials=2", "--evaluate.mse_samples_per_object=8",
            "--videos.episodes=1", "--progress=false"]
    assert main(args) == 0
    report = (out / "report.md").read_text()
    for text in ("Table 1 (success rate, %): operator `novice`", "| Still hand |", "| Fixed-time grasp |",
                 "| Tele-Pure |", "| Tele-Catch(DP-U3R) |", "| Tele-Catch(DP-U3R (shipped)) |",
                 "Rows `DP-U3R (shipped)` run the DP-U3R shipped with the package", "Table 2", "![clouds]",
                 "[video]"):
        assert text in report, text
    state = json.loads((out / "pipeline_state.json").read_text())["stages"]
    assert set(state) == {f"shadow/{s}" for s in ("collect", "train", "table2", "teleop", "videos")}
    ckpt = Path(state["shadow/train"]["outputs"]["dp_u3r"]["path"])
    assert (ckpt / "model.safetensors").exists() and (ckpt / "config.json").exists()
    curves = (out / "shadow/train/dp_u3r_curves.csv").read_text().splitlines()
    assert curves[0].startswith("step,") and "loss_recon" in curves[0] and len(curves) >= 3
    for png in ("ppo_reward_terms.png", "policy_losses.png", "point_clouds.png"):
        assert (out / "shadow/figures" / png).stat().st_size > 1000
    assert (out / "shadow/videos/ball_telepure_vs_telecatch.mp4").stat().st_size > 1000
    # a second run skips every finished stage and rewrites the report; a changed evaluation setting
    # re-runs the evaluation stages only
    capsys.readouterr()
    assert main(args) == 0
    err = capsys.readouterr().err
    assert err.count("done earlier, skipped") == 5
    assert main(args[:-4] + ["--evaluate.trials=1", "--evaluate.table2=false", "--videos.episodes=0",
                             "--progress=false"]) == 0
    err = capsys.readouterr().err
    assert "shadow/collect: done earlier" in err and "shadow/train: done earlier" in err
    assert "shadow/teleop: done earlier" not in err
    teleop = json.loads((out / "shadow/teleop/novice_seen/results.json").read_text())
    assert all(m["mean"]["trials"] == 1 for m in teleop["methods"].values())

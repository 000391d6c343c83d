"""``object_state`` through the stages: the collector records the same episodes in any setting, the operator
wrapper feeds DAIM the tracked state (never the simulator's), a policy trained by ``lerobot-train`` on a
tracked dataset is evaluated in its setting by ``telecatch eval-teleop``, and ``telecatch probe`` reads its
encoder."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from test_collect_support import TEST_OBJECTS, make_tiny_expert
from test_policies_cli import _run  # a real CLI in a subprocess, offline, one thread

BIN = Path(sys.executable).parent
STEPS = 20


def _collect(root: Path, expert: Path, object_state: str) -> Path:
    from lerobot_telecatch.expert.collect import CollectConfig, run

    assert run(CollectConfig(root=str(root), repo_id=f"test/{object_state}", checkpoint=str(expert),
                             objects=list(TEST_OBJECTS), episodes_per_object=4, episode_steps=STEPS,
                             shard_episodes=3, keep_all=True, progress=False, seed=7,
                             object_state=object_state)) == 0
    return root


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    folder = tmp_path_factory.mktemp("object_state")
    expert = make_tiny_expert(folder / "expert")
    return {m: _collect(folder / m, expert, m) for m in ("privileged", "tracked")}


def _frames(root: Path, repo_id: str):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset(repo_id, root=root)
    table = ds.hf_dataset.with_format("numpy")
    return ds, {k: np.stack(table[k]) for k in ("action", "observation.environment_state", "observation.point_cloud")}


def test_collector_records_the_same_episodes_in_the_tracked_setting(datasets):
    from lerobot_telecatch.core.dataset_schema import matches_schema

    ds_p, priv = _frames(datasets["privileged"], "test/privileged")
    ds_t, tracked = _frames(datasets["tracked"], "test/tracked")
    np.testing.assert_array_equal(tracked["action"], priv["action"])          # the expert acts on the sim
    np.testing.assert_array_equal(tracked["observation.point_cloud"], priv["observation.point_cloud"])
    assert tracked["observation.environment_state"].shape[1] == 24
    np.testing.assert_array_equal(tracked["observation.environment_state"][:, 6:],
                                  priv["observation.environment_state"][:, 13:])  # palm and fingertips
    names = ds_t.meta.features["observation.environment_state"]["names"]
    assert names[:2] == ["tracked_object_pos_x", "tracked_object_pos_y"] and matches_schema(ds_t.meta.features)
    meta = json.loads((datasets["tracked"] / "meta" / "telecatch_collection.json").read_text())
    assert meta["object_state"] == "tracked" and meta["env"]["catch_config"]["tracker"]["latency_steps"] == 2
    episodes = [json.loads(line) for line in (datasets["tracked"] / "meta" / "telecatch_episodes.jsonl").open()]
    assert {e["object_state"] for e in episodes} == {"tracked"}


def test_collector_rejects_an_unknown_setting(tmp_path):
    from lerobot_telecatch.expert.collect import CollectConfig
    from lerobot_telecatch.expert.collect_config import check_config

    with pytest.raises(ValueError, match="object_state='radar'"):
        check_config(CollectConfig(object_state="radar"), ["ball"])


def _wrapped_rollout(object_state: str, steps: int = 30):
    from lerobot_telecatch.daim.operator_env import make_teleop_env

    env = make_teleop_env(operator="novice", hand="shadow", object="ball", point_cloud=False,
                          object_state=object_state)
    obs, _ = env.reset(seed=5)
    rows = [obs]
    for _ in range(steps):
        obs, *_ = env.step(np.zeros(env.unwrapped.n_actions, dtype=np.float32))
        rows.append(obs)
    env.close()
    return rows


def test_wrapper_gives_daim_the_tracked_state_and_the_operator_the_real_scene():
    priv, tracked, none = (_wrapped_rollout(m) for m in ("privileged", "tracked", "none"))
    for a, b in zip(priv, tracked):
        np.testing.assert_array_equal(a["teleop_action"], b["teleop_action"])  # the operator sees the same scene
        np.testing.assert_array_equal(b["object_dynamics"][:3], b["environment_state"][3:6])  # tracked velocity
        np.testing.assert_array_equal(b["object_dynamics"][3:], 0.0)                         # no spin known
    assert any(np.abs(a["object_dynamics"][:3] - b["object_dynamics"][:3]).max() > 1e-3 for a, b in zip(priv, tracked))
    last = tracked[-1]
    palm = last["environment_state"][6:9]
    assert last["object_relative"][0] == pytest.approx(np.linalg.norm(last["environment_state"][0:3] - palm), abs=1e-5)
    assert all(np.isnan(o["object_dynamics"]).all() and np.isnan(o["object_relative"]).all() for o in none)


def test_tracked_policy_trains_evaluates_in_its_setting_and_probes(datasets, tmp_path):
    """A palm-frame DP-U3R (``cloud_frame=palm``: the dataset statistics reach it through ``lerobot-train``)."""
    from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, evaluate
    from lerobot_telecatch.policies.feature_probe import ProbeConfig, run as probe

    out_dir = tmp_path / "train"
    log = _run([str(BIN / "lerobot-train"), "--policy.type=dp_u3r", "--policy.reconstruction=chamfer",
                "--policy.encoder_points=64", "--policy.cloud_frame=palm", "--dataset.repo_id=test/tracked", f"--dataset.root={datasets['tracked']}",
                "--steps=2", "--batch_size=2", "--num_workers=0", "--log_freq=1", "--save_freq=2",
                f"--output_dir={out_dir}", "--policy.push_to_hub=false", "--wandb.enable=false",
                "--policy.device=cpu"])
    assert "loss_recon:" in log
    ckpt = str(out_dir / "checkpoints" / "last" / "pretrained_model")
    assert json.loads((Path(ckpt) / "config.json").read_text())["cloud_frame"] == "palm"  # the palm frame all through
    _run([str(BIN / "lerobot-eval"), f"--policy.path={ckpt}", "--env.type=telecatch", "--env.object_state=tracked",
          "--env.episode_length=12", "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={tmp_path / 'le'}",
          "--policy.device=cpu"])
    assert json.loads((tmp_path / "le" / "eval_info.json").read_text())["overall"]["n_episodes"] == 1
    cfg = EvalTeleopConfig(objects=["ball"], trials=1, operator="novice", policies={"t": ckpt}, mixers=["daim"],
                           include_tele_pure=False, include_baselines=False, progress=False, plot=False,
                           out=str(tmp_path / "eval"))
    results = evaluate(cfg)
    assert {m["object_state"] for m in results["methods"].values()} == {"tracked"}
    with pytest.raises(ValueError, match="object_state='privileged', but policies.t was trained with object_state='tracked'"):
        evaluate(EvalTeleopConfig(**{**vars(cfg), "object_state": "privileged"}))
    assert probe(ProbeConfig(policies={"tracked chamfer": ckpt}, dataset_root=str(datasets["privileged"]),
                             dataset_repo_id="test/privileged", split=0, out_dir=str(tmp_path / "probe"))) == 0
    report = json.loads((tmp_path / "probe" / "probe.json").read_text())
    assert set(report["rows"]) == {"tracked chamfer", "random dp_u3r encoder"}
    assert all(0.0 <= r["category_accuracy"] <= 1.0 for r in report["rows"].values())
    with pytest.raises(ValueError, match="too few episodes"):  # the val split: one episode per object
        probe(ProbeConfig(policies={"t": ckpt}, dataset_root=str(datasets["privileged"]), dataset_repo_id="test/privileged"))
    with pytest.raises(ValueError, match="not the privileged state"):
        probe(ProbeConfig(policies={"t": ckpt}, dataset_root=str(datasets["tracked"]), dataset_repo_id="test/tracked"))

"""The synthetic operator: deterministic per seed; each of the four failure modes (and tremor) visible.

Expert skill tests use a tiny random-weight expert written with ``export_actor`` (no trained file):
open-loop ones replay one recorded observation stream to several operators, so any difference between
their outputs comes from the error model under test. Heuristic-skill tests keep ``skill="heuristic"``.
"""
import json
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from lerobot_env_telecatch.catch_env import TelecatchEnv
from lerobot_telecatch.daim.retarget import HUMAN_JOINTS, Retargeter
from lerobot_telecatch.daim.operator_models import FLEX_MASK, ballistic, closing_level, time_to_height
from lerobot_telecatch.daim.operator_profile import OperatorProfile, load_profile
from lerobot_telecatch.daim.operator_skills import ExpertObservation
from lerobot_telecatch.daim.synthetic_operator import SyntheticOperator

torch.set_num_threads(1)
OBJECTS = ["ball", "teapot"]


@pytest.fixture(scope="module")
def env():
    # no domain randomisation: the object falls at exactly g, so ballistic predictions can be checked
    return TelecatchEnv(hand="shadow", object="ball", point_cloud=False, randomize=False, render_mode=None)


@pytest.fixture(scope="module")
def tiny_expert(tmp_path_factory, env):
    """A random-weight ShadowHand expert in the shipped format (expert.json + expert.safetensors)."""
    from lerobot_telecatch.expert.checkpoint import ExpertMeta, ExpertPolicy, export_actor
    from lerobot_telecatch.expert.observations import observation_dim

    torch.manual_seed(0)
    obs_dim = observation_dim(len(env.idx.hand_qpos), env.n_actions, len(OBJECTS))
    mlp = torch.nn.Sequential(torch.nn.Linear(obs_dim, 32), torch.nn.ELU(), torch.nn.Linear(32, env.n_actions))
    with torch.no_grad():  # large enough weights that the action follows the object visibly
        for layer in (mlp[0], mlp[2]):
            layer.weight.mul_(3.0)
    meta = ExpertMeta(hand="shadow", objects=OBJECTS, obs_dim=obs_dim, num_actions=env.n_actions, hidden_dims=[32],
                      activation="elu", train={"command": "tests: random weights", "iterations": 0})
    folder = export_actor(SimpleNamespace(mlp=mlp, obs_normalization=False), meta, tmp_path_factory.mktemp("expert"))
    return ExpertPolicy.load(folder)


@pytest.fixture(scope="module")
def height_expert(tmp_path_factory, env):
    """A hand-set "expert" whose finger action is a linear function of the object's height above the palm
    (closing as it comes down) and whose base action is zero: its intent shows timing shifts exactly."""
    from lerobot_telecatch.expert.checkpoint import ExpertMeta, ExpertPolicy, export_actor

    lay = ExpertObservation(len(env.idx.hand_qpos), env.n_actions, len(OBJECTS))
    mlp = torch.nn.Sequential(torch.nn.Linear(lay.dim, 1), torch.nn.ELU(), torch.nn.Linear(1, env.n_actions))
    with torch.no_grad():
        for p in mlp.parameters():
            p.zero_()
        mlp[0].weight[0, lay.obj_palm.start + 2] = 1.0   # 5 x (object - palm) height, ~1.3 at launch
        mlp[2].weight[6:, 0] = -0.8
        mlp[2].bias[6:] = 0.3
    meta = ExpertMeta(hand="shadow", objects=OBJECTS, obs_dim=lay.dim, num_actions=env.n_actions, hidden_dims=[1],
                      activation="elu", train={"command": "tests: hand-set weights", "iterations": 0})
    folder = export_actor(SimpleNamespace(mlp=mlp, obs_normalization=False), meta, tmp_path_factory.mktemp("hexp"))
    return ExpertPolicy.load(folder)


def _with(**kw):
    return OperatorProfile(name="probe", **kw)


def _heur(**kw):
    return OperatorProfile(name="probe", skill="heuristic", **kw)


def _rollout(env, profile, seed, env_seed=7, steps=30, **kwargs):
    op = SyntheticOperator.for_env(profile, env, seed=seed, **kwargs)
    obs, _ = env.reset(seed=env_seed)
    op.reset(seed=seed)
    actions, frames, levels = [], [], []
    for _ in range(steps):
        a = op.act(obs)
        actions.append(a)
        frames.append(op.frame_angles.copy())
        levels.append(op.level)
        obs, *_ = env.step(a)
    return np.array(actions), np.array(frames), np.array(levels), op


@pytest.fixture(scope="module")
def stream(env):
    """One recorded observation stream (a throw, the hand held still) for open-loop comparisons."""
    obs, _ = env.reset(seed=11)
    out = [obs]
    for _ in range(29):
        obs, *_ = env.step(np.zeros(env.n_actions))
        out.append(obs)
    return out


def _replay(env, stream, profile, tiny_expert, seed=0):
    """Feed ``stream`` to an operator (no env access: the observation is rebuilt from the dicts)."""
    op = SyntheticOperator(profile, "shadow", env.action_names, env.idx.ctrl_low, env.idx.ctrl_high, seed=seed,
                           expert=tiny_expert, object_name="ball", episode_steps=env.cfg.episode_steps)
    rec = {k: [] for k in ("action", "angles", "wrist", "fingers", "intent", "perceived")}
    for obs in stream:
        rec["action"].append(op.act(obs))
        rec["angles"].append(op.frame_angles.copy())
        rec["wrist"].append(op.retargeter.wrist.base_targets(op.frame_wrist))
        rec["fingers"].append(op.finger_intent.copy())
        rec["intent"].append(op.intent.copy())
        rec["perceived"].append(op.perceived.copy())
    return {k: np.array(v) for k, v in rec.items()}, op


# ---- profiles and helpers --------------------------------------------------------------------------

def test_profiles_load():
    for name in ("novice", "expert"):
        p = load_profile(name)
        assert p.name == name and p.skill == "expert"
    assert load_profile("ideal").skill == "expert"
    assert load_profile("novice").timing_std_s > load_profile("expert").timing_std_s
    assert load_profile("novice").reaction_delay_s > load_profile("expert").reaction_delay_s
    with pytest.raises(FileNotFoundError):
        load_profile("nobody")
    with pytest.raises(ValueError):
        OperatorProfile.from_dict({"name": "x", "typo_field": 1})
    with pytest.raises(ValueError):
        OperatorProfile(skill="telepathy")


def test_ballistic_prediction():
    assert time_to_height(1.0, 0.0, 1.0) == 0.0
    assert time_to_height(0.5 + 4.905, 0.0, 0.5) == pytest.approx(1.0, rel=1e-4)
    assert closing_level(0.0, 0.1, 0.1, 1.0, 0.2) == 0.2
    assert closing_level(1.0, 0.1, 0.1, 0.7, 0.2) == pytest.approx(0.7)
    pos, vel = ballistic(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), 0.1)
    assert np.allclose(pos, [0.1, 0.0, 1.0 - 0.5 * 9.81 * 0.01]) and np.allclose(vel, [1.0, 0.0, -0.981])
    pos, _ = ballistic(np.array([0.0, 0.0, 0.6]), np.zeros(3), 1.0, floor_z=0.5)  # stops at the hand
    assert pos[2] == pytest.approx(0.5)


# ---- the expert skill: checkpoint, observation, the glove code path ---------------------------------

def test_expert_skill_found_or_falls_back(env, tiny_expert, tmp_path, monkeypatch):
    op = SyntheticOperator.for_env(_with(), env, expert=tiny_expert)
    assert op.skill == "expert" and op.slot == 0 and op.info()["expert_iterations"] == 0
    op = SyntheticOperator.for_env(_with(), env, expert=str(tiny_expert_folder(tiny_expert, tmp_path)))
    assert op.skill == "expert"
    # no checkpoint anywhere: the heuristic skill (logged), or an error when the profile says so
    import lerobot_telecatch.expert.checkpoint as ckpt

    monkeypatch.setattr(ckpt, "shipped_expert_dir", lambda hand: tmp_path / "none" / hand)
    op = SyntheticOperator.for_env(_with(expert_checkpoint=str(tmp_path / "missing")), env)
    assert op.skill == "heuristic" and op.info()["skill"] == "heuristic"
    with pytest.raises(FileNotFoundError, match="no expert checkpoint"):
        SyntheticOperator.for_env(_with(expert_checkpoint=None, skill_fallback="error"), env)
    # the profile's path template, relative paths from the repository root or an absolute one
    folder = tiny_expert_folder(tiny_expert, tmp_path / "runs")
    op = SyntheticOperator.for_env(_with(expert_checkpoint=str(folder).replace("shadow", "{hand}")), env)
    assert op.skill == "expert"
    with pytest.raises(ValueError, match="hand"):
        SyntheticOperator.for_env(_with(), TelecatchEnv(hand="linker16", object="ball", point_cloud=False,
                                                        render_mode=None), expert=tiny_expert)


def test_the_profiles_expert_checkpoint_wins_over_the_shipped_expert(env, tiny_expert, tmp_path):
    """A profile that names another expert gets it although the hand has a shipped one; null means the shipped
    one; a shipped checkpoint can be named by its folder name."""
    from lerobot_telecatch.expert.checkpoint import shipped_expert_dir

    shipped = shipped_expert_dir("shadow")
    assert (shipped / "expert.safetensors").is_file()
    folder = tiny_expert_folder(tiny_expert, tmp_path / "other")
    op = SyntheticOperator.for_env(_with(expert_checkpoint=str(folder)), env)
    assert op.skill == "expert" and op.expert.meta.train.get("iterations") == 0   # the tiny one, not the shipped
    default = SyntheticOperator.for_env(_with(expert_checkpoint=None), env).expert.meta
    assert default.train["iterations"] == json.loads((shipped / "expert.json").read_text())["train"]["iterations"]
    by_name = SyntheticOperator.for_env(_with(expert_checkpoint="expert_{hand}_seed5"), env).expert.meta
    seed5 = json.loads((shipped.parent / "expert_shadow_seed5" / "expert.json").read_text())
    assert by_name.train["seed"] == seed5["train"]["seed"] != default.train["seed"]
    from lerobot_telecatch.daim.operator_profile import expert_candidates

    assert expert_candidates("shadow", _with(expert_checkpoint=str(folder))) == [folder]


@pytest.mark.parametrize("profile", ["expert", "novice"])
def test_the_shipped_profiles_skill_is_the_gaussian_expert_whatever_the_default(env, profile):
    """The operators' skill does not follow the hand's default expert (core.defaults): ``expert`` and ``novice``
    name ``expert_{hand}``, the Gaussian PPO expert their tables were measured with."""
    from lerobot_telecatch.core.resources import package_file

    meta = SyntheticOperator.for_env(load_profile(profile), env).expert.meta
    gaussian = json.loads((package_file("checkpoints/expert_shadow") / "expert.json").read_text())
    assert meta.distribution == "gaussian" and meta.train["iterations"] == gaussian["train"]["iterations"]


def tiny_expert_folder(expert, root):
    from lerobot_telecatch.expert.checkpoint import ExpertPolicy, export_actor

    folder = root / "expert_shadow"
    export_actor(SimpleNamespace(mlp=expert.mlp, obs_normalization=False), expert.meta, folder)
    assert ExpertPolicy.load(folder).meta.hand == "shadow"
    return folder


def test_observation_rebuilt_from_dict_matches_simulator(env, tiny_expert):
    from lerobot_telecatch.expert.observations import privileged_observation

    lay = ExpertObservation(len(env.idx.hand_qpos), env.n_actions, len(OBJECTS))
    assert lay.dim == tiny_expert.meta.obs_dim
    obs, _ = env.reset(seed=3)
    for _ in range(5):
        obs, *_ = env.step(np.zeros(env.n_actions))
    prev = np.linspace(-1, 1, env.n_actions)
    ref = privileged_observation(env, prev, 1, len(OBJECTS))
    from lerobot_env_telecatch import sim_state as S

    mine = lay.from_dict(np.asarray(obs["environment_state"], float), np.asarray(obs["agent_pos"], float),
                         S.hand_qvel(env.data, env.idx), prev, env.step_count / env.cfg.episode_steps, 1)
    assert np.allclose(np.clip(mine, -5, 5), ref, atol=1e-5)


def test_ideal_operator_reproduces_the_expert_through_the_glove(env, tiny_expert):
    """Intent -> robot targets -> glove angles (inverse retargeting) -> forward retargeting gives the
    expert's own action back wherever the glove map can express it; the action is exactly what a real
    glove frame with these angles and wrist pose produces."""
    a, _, _, op = _rollout(env, _with(max_wrist_speed_mps=1e3), seed=0, steps=12, expert=tiny_expert)
    names = [n.rsplit(":", 1)[-1] for n in env.action_names]
    exact = [names.index(s) for s in ("A_FFJ2", "A_MFJ2", "A_RFJ2", "A_FFJ1", "A_MFJ1", "A_RFJ1", "A_THJ3",
                                      "A_THJ0")]
    expected = np.clip(op.intent, -1, 1)
    assert np.allclose(a[-1, :6], expected[:6], atol=1e-5)          # the wrist pose carries the base
    assert np.allclose(a[-1, exact], expected[exact], atol=1e-4)    # the inverse map round-trips
    glove = Retargeter("shadow", env.action_names, env.idx.ctrl_low, env.idx.ctrl_high, op.retargeter.calibration)
    assert np.array_equal(a[-1], glove.action(op.frame_angles, op.frame_wrist))


def test_deterministic_per_seed(env, tiny_expert):
    a1, f1, _, op1 = _rollout(env, "novice", seed=3, expert=tiny_expert)
    a2, f2, _, op2 = _rollout(env, "novice", seed=3, expert=tiny_expert)
    a3, _, _, op3 = _rollout(env, "novice", seed=4, expert=tiny_expert)
    assert op1.skill == "expert"
    assert np.array_equal(a1, a2) and np.array_equal(f1, f2)
    assert not np.array_equal(a1, a3)
    assert op1.info() == op2.info() != op3.info()
    h1, *_ = _rollout(env, _heur(timing_std_s=0.05, pose_std_m=0.02), seed=3)
    h2, *_ = _rollout(env, _heur(timing_std_s=0.05, pose_std_m=0.02), seed=3)
    assert np.array_equal(h1, h2)


# ---- the failure modes, expert skill (open loop: one observation stream) -------------------------------

def test_perception_delay_noise_and_compensation(env, stream, tiny_expert):
    ideal, _ = _replay(env, stream, _with(), tiny_expert)
    truth = np.array([np.asarray(o["environment_state"], float)[:13] for o in stream])
    assert np.allclose(ideal["perceived"], truth)
    late, _ = _replay(env, stream, _with(reaction_delay_s=0.05), tiny_expert)     # 3 ticks
    assert np.allclose(late["perceived"][3:], truth[:-3]) and np.allclose(late["perceived"][:3], truth[0])
    assert np.abs(late["intent"] - ideal["intent"]).max() > 0.05                 # the expert acts on it
    comp, _ = _replay(env, stream, _with(reaction_delay_s=0.05, delay_compensation=1.0), tiny_expert)
    flight = slice(3, 8)   # in free flight the prediction catches up with the truth
    assert np.abs(comp["perceived"][flight, :3] - truth[flight, :3]).max() < 2e-3
    assert np.abs(late["perceived"][flight, :3] - truth[flight, :3]).max() > 5e-3
    noisy, _ = _replay(env, stream, _with(perception_pos_std_m=0.01, perception_bias_std_m=0.02), tiny_expert)
    d = noisy["perceived"][:, :3] - truth[:, :3]
    assert 0.003 < np.abs(d - d.mean(0)).mean() < 0.02 and np.abs(d.mean(0)).max() > 0.005  # noise + bias


def test_timing_error_shifts_the_fingers_against_the_wrist(env, stream, tiny_expert, height_expert):
    ideal, _ = _replay(env, stream, _with(), tiny_expert)
    late, op = _replay(env, stream, _with(timing_bias_s=0.05), tiny_expert)       # 3 ticks late
    assert op.errors.timing_s == pytest.approx(0.05)
    assert np.allclose(late["fingers"][3:], ideal["fingers"][:-3], atol=1e-9)    # what it meant 3 ticks ago
    assert np.allclose(late["fingers"][:3], ideal["fingers"][0])
    assert np.allclose(late["wrist"], ideal["wrist"])                             # the wrist is on time
    assert np.abs(late["action"][:, 6:] - ideal["action"][:, 6:]).max() > 0.05
    # early: the fingers play what the operator will mean 3 ticks from now (the throw anticipated)
    ideal, _ = _replay(env, stream, _with(), height_expert)
    early, _ = _replay(env, stream, _with(timing_bias_s=-0.05), height_expert)
    assert np.allclose(early["wrist"], ideal["wrist"])
    flight = slice(0, 8)   # the object is still well above the palm 3 ticks later
    assert np.abs(ideal["fingers"][3:11] - ideal["fingers"][0:8]).max() > 0.05   # the intent does move
    assert np.allclose(early["fingers"][flight], ideal["fingers"][3:11], atol=5e-3)
    assert np.abs(early["action"][:, 6:] - ideal["action"][:, 6:]).max() > 0.05


def test_pose_error_offsets_the_wrist(env, stream, tiny_expert):
    fast = dict(max_wrist_speed_mps=1e3)
    ideal, _ = _replay(env, stream, _with(**fast), tiny_expert)
    off, op = _replay(env, stream, _with(pose_std_m=0.02, pose_z_std_m=0.01, orientation_std_rad=0.1, **fast),
                      tiny_expert)
    e = op.errors
    want = np.concatenate([e.pose_xy_m, [e.pose_z_m], e.orientation_rad, [0.0]])
    assert np.abs(want[:5]).min() > 0
    lo, hi = env.idx.ctrl_low[:6], env.idx.ctrl_high[:6]
    expected = np.clip(ideal["wrist"] + want, lo, hi)
    assert np.allclose(off["wrist"], expected, atol=1e-9)
    assert np.abs(off["action"][:, :5] - ideal["action"][:, :5]).max() > 0.05
    assert np.allclose(off["fingers"], ideal["fingers"])                          # the fingers are not


def test_grip_error_scales_flexion(env, stream, tiny_expert):
    ideal, _ = _replay(env, stream, _with(), tiny_expert)
    for bias in (-0.5, 0.3):
        g, op = _replay(env, stream, _with(grip_bias=bias), tiny_expert)
        assert op.errors.grip == pytest.approx(1 + bias)
        # the default calibration's open hand is 0 rad: scaling relative to it scales the angles
        assert np.allclose(g["angles"][:, FLEX_MASK], (1 + bias) * ideal["angles"][:, FLEX_MASK])
        assert np.allclose(g["angles"][:, ~FLEX_MASK], ideal["angles"][:, ~FLEX_MASK])
        assert np.allclose(g["wrist"], ideal["wrist"])


def test_retargeting_error_same_human_different_robot(env, stream, tiny_expert):
    ideal, _ = _replay(env, stream, _with(), tiny_expert)
    mis, _ = _replay(env, stream, _with(retarget_scale_std=0.2, retarget_offset_std=0.1), tiny_expert)
    assert np.allclose(ideal["angles"], mis["angles"])                 # the human hand did the same thing ...
    assert np.abs(mis["action"][:, 6:] - ideal["action"][:, 6:]).max() > 0.05  # ... the robot hand did not
    assert np.allclose(mis["action"][:, :6], ideal["action"][:, :6])


def test_tremor_visible_in_glove_and_wrist(env, stream, tiny_expert):
    ideal, _ = _replay(env, stream, _with(), tiny_expert)
    shaky, _ = _replay(env, stream, _with(tremor_angle_rad=0.05, tremor_pos_m=0.003), tiny_expert)
    d = shaky["angles"] - ideal["angles"]
    assert 0.01 < np.abs(d).max() <= 0.05 + 1e-9
    w = shaky["wrist"][:, :3] - ideal["wrist"][:, :3]
    assert 0.001 < np.abs(w).max() <= 0.003 + 1e-9


def test_every_failure_mode_changes_the_closed_loop(env, tiny_expert):
    """In the env (closed loop), each error model alone changes what the robot does."""
    base, *_ = _rollout(env, _with(), seed=0, steps=20, expert=tiny_expert)
    for kw in (dict(timing_bias_s=0.05), dict(timing_bias_s=-0.05), dict(pose_std_m=0.02),
               dict(perception_bias_std_m=0.02), dict(reaction_delay_s=0.05), dict(grip_bias=-0.4),
               dict(retarget_scale_std=0.1), dict(tremor_angle_rad=0.03)):
        a, *_ = _rollout(env, _with(**kw), seed=0, steps=20, expert=tiny_expert)
        assert np.abs(a - base).max() > 0.01, kw


# ---- the heuristic skill (kept for comparisons and as the fallback) -----------------------------------

def test_heuristic_timing_error_shifts_closing(env):
    _, _, early, op_e = _rollout(env, _heur(timing_bias_s=-0.08), seed=0)
    _, _, late, op_l = _rollout(env, _heur(timing_bias_s=+0.08), seed=0)
    assert op_l.t_close - op_e.t_close == pytest.approx(0.16, abs=0.02)
    first = lambda lv: int(np.argmax(lv > lv[0] + 1e-6))  # noqa: E731
    assert first(late) - first(early) >= 8   # ~0.16 s = ~10 ticks later


def test_heuristic_pose_error_moves_wrist(env):
    a0, *_ = _rollout(env, _heur(), seed=0)
    a1, *_ = _rollout(env, _heur(pose_std_m=0.03, orientation_std_rad=0.1), seed=0)
    assert np.abs(a1[-1, :2] - a0[-1, :2]).max() > 0.05     # base x/y targets (normalised) differ
    assert np.abs(a1[-1, 3:5] - a0[-1, 3:5]).max() > 0.02    # palm tilt differs


def test_heuristic_grip_error_changes_closure(env):
    _, _, weak, _ = _rollout(env, _heur(grip_level=1.0, grip_bias=-0.5), seed=0, steps=45)
    _, _, strong, _ = _rollout(env, _heur(grip_level=1.0, grip_bias=0.3), seed=0, steps=45)
    assert weak.max() == pytest.approx(0.5, abs=0.01) and strong.max() == pytest.approx(1.3, abs=0.01)


def test_heuristic_retargeting_error_same_human_different_robot(env):
    a0, f0, _, _ = _rollout(env, _heur(), seed=0, steps=8)  # before contact: same human input
    a1, f1, _, _ = _rollout(env, _heur(retarget_scale_std=0.2, retarget_offset_std=0.1), seed=0, steps=8)
    assert np.allclose(f0, f1)                      # the human hand did the same thing ...
    assert np.abs(a1[:, 6:] - a0[:, 6:]).max() > 0.05  # ... the robot hand did not


def test_heuristic_tremor_visible_in_glove_angles(env):
    _, f0, _, _ = _rollout(env, _heur(), seed=0)
    _, f1, _, _ = _rollout(env, _heur(tremor_angle_rad=0.05, tremor_pos_m=0.003), seed=0)
    d = f1 - f0
    assert 0.01 < np.abs(d).max() < 0.1


@pytest.mark.parametrize("hand", ["linker16", "linker20"])
def test_drives_other_hands(hand):
    e = TelecatchEnv(hand=hand, object="ball", point_cloud=False, render_mode=None)
    a, *_ = _rollout(e, "expert", seed=1, steps=10)   # no expert for these hands: the heuristic skill
    assert a.shape == (10, e.n_actions) and np.isfinite(a).all()


def test_grip_scales_flexions_only():
    assert len(HUMAN_JOINTS) == 20 and FLEX_MASK.sum() == 15  # 3 thumb + 4 x 3 finger flexions
    assert not FLEX_MASK[[i for i, j in enumerate(HUMAN_JOINTS) if j.endswith("spread")]].any()

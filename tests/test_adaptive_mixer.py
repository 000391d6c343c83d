"""The ``adaptive`` mixer (ours, session 15): one arm (a mixer spec) per episode, drawn by Thompson sampling
from how the session's earlier episodes ended, as judged by the hook. The bandit against a simulated
Bernoulli world and a hand-worked posterior, the arm list's errors, then through ``select_action`` /
``reset`` of a small random-weight diffusion policy: an episode of an arm is that arm's mixer bit for bit,
and its judged outcome moves the next draw."""
import random

import pytest
import torch

from lerobot_telecatch.core.daim_config import MIXERS, DAIMConfig, arm_configs, parse_mixer_spec
from lerobot_telecatch.daim.adaptive_arms import AdaptiveArms, ThompsonArms
from lerobot_telecatch.daim.agency import summarise
from lerobot_telecatch.daim.denoise_hook import attach_daim
from test_daim_integration import tiny_checkpoint  # noqa: F401  (the fixture)
from test_guarded_mixer import A, FLYING, HELD, _tick, policy  # noqa: F401  (the fixture)

torch.set_num_threads(1)


def test_adaptive_is_a_mixer_and_its_arms_are_mixer_specs():
    assert "adaptive" in MIXERS
    arms = arm_configs(DAIMConfig(mixer="adaptive"))
    assert [(a.mixer, a.beta_v) for a in arms] == [("none", 10.0), ("daim", 10.0), ("daim", 1.0)]
    cfg = parse_mixer_spec("adaptive:arms=none|anchored:authority_rise_s=0.25;slip_margin_m=0.02,arm_seed=3,u0=2")
    none, anchored = arm_configs(cfg)
    assert cfg.arm_seed == 3 and isinstance(cfg.arm_seed, int)
    assert (anchored.mixer, anchored.authority_rise_s, anchored.slip_margin_m) == ("anchored", 0.25, 0.02)
    assert none.u0 == anchored.u0 == 2.0   # a field the arm leaves unset comes from the adaptive config


@pytest.mark.parametrize("arms, match", [("daim", "at least two"), ("daim||none", "at least two"),
                                         ("none|adaptive", "cannot itself"), ("none|dain", "arm 'dain'"),
                                         ("none|daim:beta=1", "beta=1")])
def test_a_bad_arm_list_is_one_error_naming_arms(arms, match):
    with pytest.raises(ValueError, match=match) as err:
        DAIMConfig(mixer="adaptive", arms=arms)
    assert "arms=" in str(err.value)
    with pytest.raises(ValueError, match="say_margin"):
        DAIMConfig(mixer="adaptive", say_margin=1.0)


def test_the_posterior_counts_outcomes_and_the_draws_are_seeded():
    bandit = ThompsonArms(3, seed=0)
    bandit.update(0, [True, True, False])
    bandit.update(2, [False])
    assert bandit.means() == pytest.approx([3 / 5, 1 / 2, 1 / 3])   # Beta(1 + wins, 1 + losses)
    again = ThompsonArms(3, seed=0)
    again.update(0, [True, True, False])
    again.update(2, [False])
    assert [bandit.choose() for _ in range(50)] == [again.choose() for _ in range(50)]


def test_the_margin_runs_the_arm_with_the_most_say_within_it_of_the_best_draw():
    rng = random.Random(7)
    draws = [rng.betavariate(1, 1) for _ in range(3)]
    for margin in (0.0, 0.1, 0.3, 0.99):
        expected = max(i for i, d in enumerate(draws) if d >= max(draws) - margin)
        assert ThompsonArms(3, seed=7).choose(margin) == expected
    assert ThompsonArms(3, seed=7).choose(0.99) == 2     # a margin of ~1: always the most say


def _session(rates, margin, seed, n=300, budget=None):
    """The arms a bandit runs over n episodes of a Bernoulli world with these catch rates."""
    world, bandit, picks = random.Random(100 + seed), ThompsonArms(len(rates), seed=seed), []
    for _ in range(n):
        arm = bandit.choose(margin, budget)
        picks.append(arm)
        bandit.update(arm, [world.random() < rates[arm]])
    return picks


@pytest.mark.parametrize("rates, margin, best", [([0.90, 0.60, 0.75], 0.0, 0), ([0.90, 0.80, 0.95], 0.02, 2)])
def test_thompson_sampling_finds_the_better_arm_of_a_bernoulli_world(rates, margin, best):
    picks = _session(rates, margin, seed=1)
    assert picks[-100:].count(best) >= 70
    assert sum(rates[a] for a in picks) / 300 > rates[best] - 0.05   # the session's mean catch rate


def test_between_equal_arms_the_margin_prefers_the_one_with_more_say():
    rates = [0.90, 0.90, 0.60]        # arm 1 has more say than arm 0 and catches as often
    share = lambda margin: sum(_session(rates, margin, seed).count(1) for seed in range(20)) / (20 * 300)
    plain, preferring = share(0.0), share(0.05)
    assert 0.35 < plain < 0.6          # plain Thompson sampling splits the two equal arms
    assert preferring > plain + 0.1


def test_the_session_judges_an_episode_by_its_last_tick_and_draws_again():
    session = AdaptiveArms(DAIMConfig(mixer="adaptive", arms="none|daim"))
    first = session.arm
    assert session.next_episode() is session.config and session.arm == first and not session.history  # no ticks
    session.tick([FLYING])
    session.tick([HELD])             # secure at the last tick: a catch
    session.next_episode()
    assert session.history == [(first, [True])] and session.bandit.wins[first] == 1
    session.tick([HELD])
    session.tick([FLYING])           # it left the hand: a drop
    arm = session.arm
    session.next_episode()
    assert session.history[-1] == (arm, [False])


def _episode(policy, ref, ticks_of_arm):
    """One episode through reset / select_action, its ticks chosen by the arm the reset drew; returns the
    actions and that arm."""
    policy.reset()
    arm = policy._daim_handle.adaptive.label
    torch.manual_seed(0)
    return [policy.select_action(_tick(ref, rel)) for rel in ticks_of_arm(arm)], arm


def _plain(policy, cfg, ref, ticks):
    attach_daim(policy, cfg)
    policy.reset()
    torch.manual_seed(0)
    return [policy.select_action(_tick(ref, rel)) for rel in ticks]


def test_each_episode_runs_its_arm_bit_for_bit_and_outcomes_steer_the_draws(policy):
    ref = torch.rand(1, A, generator=torch.Generator().manual_seed(5)) * 2 - 1
    caught, dropped = [FLYING] * 3 + [HELD] * 3, [FLYING] * 3 + [HELD] + [FLYING] * 2
    spec = "none|daim:beta_v=1"
    attach_daim(policy, DAIMConfig(mixer="adaptive", arms=spec, arm_seed=4))
    episodes = []
    for _ in range(12):   # the policy-alone arm always catches here, the other always drops
        episodes.append(_episode(policy, ref, lambda arm: caught if arm == "none" else dropped)[::-1])
    handle = policy._daim_handle
    ran = [arm for arm, _ in episodes]
    # the judged outcomes: each episode of 'none' ran the catching ticks, the others the dropping ticks
    assert [o for _, o in handle.adaptive.history] == [[a == "none"] for a in ran[:-1]]
    assert ran[-4:] == ["none"] * 4 and handle.adaptive.bandit.wins[0] >= 4
    assert summarise([{"arm": a} for a in ran])["arms"] == {a: ran.count(a) for a in dict.fromkeys(ran)}
    # an episode of an arm is that mixer's episode, bit for bit
    for arm, actions in episodes[-1:] + [e for e in episodes if e[0] != "none"][:1]:
        cfg = parse_mixer_spec(arm)
        ticks = caught if arm == "none" else dropped
        plain = _plain(policy, cfg, ref, ticks)
        assert all(torch.equal(a, b) for a, b in zip(actions, plain)), arm
    assert policy._daim_handle.adaptive is None          # a plain config ends the session
    attach_daim(policy, DAIMConfig(mixer="adaptive", arms=spec, arm_seed=4))
    assert policy._daim_handle.adaptive.bandit.wins == [0, 0]   # a new config: a new session


def test_adaptive_needs_the_objects_motion_relative_to_the_palm(policy):
    attach_daim(policy, DAIMConfig(mixer="adaptive"))
    policy.reset()
    batch = _tick(torch.zeros(1, A), HELD)
    del batch["observation.object_relative"]
    with pytest.raises(KeyError, match="'adaptive' mixer needs the object's motion relative to the palm"):
        policy.select_action(batch)


def test_eval_teleop_records_each_episodes_arm_and_judgement(tiny_checkpoint, tmp_path):
    """Through eval-teleop on the real env: every episode of the `adaptive` row says which arm ran and whether
    the hook judged it a catch; the method's agency counts the arms; with arms `none|none` (the policy alone
    either way) the row's outcomes are the policy alone's, throw by throw."""
    from lerobot_telecatch.daim.eval_teleop import EvalTeleopConfig, evaluate

    cfg = EvalTeleopConfig(objects=["ball"], trials=3, operator="expert", policies={"dp": tiny_checkpoint},
                           mixers=["adaptive:arms=none|daim", "adaptive:arms=none|none"], episode_length=15,
                           include_tele_pure=False, include_baselines=False, progress=False)
    res = evaluate(cfg)
    rows = res["episodes"]["adaptive:arms=none|daim:dp"]
    assert [r["arm"] for r in rows] and {r["arm"] for r in rows} <= {"none", "daim"}
    assert all(isinstance(r["judged_caught"], bool) for r in rows)
    arms = res["methods"]["adaptive:arms=none|daim:dp"]["agency"]["arms"]
    assert arms == {a: [r["arm"] for r in rows].count(a) for a in arms} and sum(arms.values()) == 3
    alone = [r["success"] for r in res["episodes"]["policy:dp"]]
    assert [r["success"] for r in res["episodes"]["adaptive:arms=none|none:dp"]] == alone

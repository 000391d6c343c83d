"""The ``adaptive`` mixer's ``say_budget`` (session 19): conservative exploration. The pessimistic estimate and
the budget test on hand-worked numbers, the fall-back from the drawn arm to arms with less say, and in a
simulated Bernoulli world the session's catches against its first arm's with and without the budget."""
import math

import pytest

from lerobot_telecatch.core.daim_config import DAIMConfig, parse_mixer_spec
from lerobot_telecatch.daim.adaptive_arms import AdaptiveArms, ThompsonArms, pessimistic_rate, within_budget
from test_adaptive_mixer import _session


def test_the_pessimistic_rate_is_the_posterior_mean_less_one_deviation():
    assert pessimistic_rate(0, 0) == pytest.approx(0.5 - math.sqrt(1 / 12))   # Beta(1, 1): var 1/12
    # Beta(9, 2): mean 9/11, variance 9 * 2 / (11^2 * 12)
    assert pessimistic_rate(8, 1) == pytest.approx(9 / 11 - math.sqrt(18 / (121 * 12)))


def test_the_budget_test_counts_the_next_episodes_against_the_baseline_over_all():
    # 9 of 10 caught, the next at 0.5: 9.5 < 0.98 * 11 * 0.9 = 9.702; with 10 of 10: 10.5 >= 9.702
    assert not within_budget(9, 10, 0.9, 0.5, 1, 0.02)
    assert within_budget(10, 10, 0.9, 0.5, 1, 0.02)
    # a batch of 4 next outcomes: 10 + 2 = 12 < 0.98 * 14 * 0.9 = 12.35
    assert not within_budget(10, 10, 0.9, 0.5, 4, 0.02)
    assert within_budget(0, 0, 0.5, 0.5, 1, 0.0) and not within_budget(0, 0, 0.5, 0.4, 1, 0.0)   # bar met exactly


def test_an_arm_the_budget_cannot_afford_gives_way_to_the_next_with_less_say():
    bandit = ThompsonArms(3, seed=7)
    assert bandit.choose(0.99) == 2 and ThompsonArms(3, seed=7).choose(0.99, budget=0.99) == 2
    assert ThompsonArms(3, seed=7).choose(0.99, budget=0.0) == 0   # no catches yet to spend
    bandit = ThompsonArms(3, seed=7)
    bandit.update(0, [True] * 20)
    bandit.update(1, [True] * 5)
    bandit.update(2, [False] * 2)
    # 25 caught of 27, arm 0's mean 21/22; at budget 0.05 the bar is 0.95 * 28 * 21/22 = 25.39:
    # arm 2 (0 of 2: 25 + 0.056) falls short, arm 1 (5 of 5: 25 + 0.733) clears it
    assert bandit.choose(0.99, budget=0.05) == 1
    for seed in range(20):   # a session with budget 0 starts on its first arm whatever its stream draws
        assert AdaptiveArms(DAIMConfig(mixer="adaptive", say_budget=0.0, arm_seed=seed)).arm == 0
    assert any(AdaptiveArms(DAIMConfig(mixer="adaptive", arm_seed=seed)).arm for seed in range(20))


def _deficit_and_share(rates, budget, seeds=40, n=300, margin=0.02):
    """Mean points of expected catches below always running arm 0, and the share of the last arm."""
    sessions = [_session(rates, margin, seed, n, budget) for seed in range(seeds)]
    deficit = sum(100 * sum(rates[0] - rates[a] for a in picks) / n for picks in sessions) / seeds
    return deficit, sum(picks.count(len(rates) - 1) / n for picks in sessions) / seeds


def test_the_budget_bounds_what_exploring_bad_arms_costs_and_keeps_the_say_of_good_ones():
    bad = [0.90, 0.50, 0.55]        # the operator's arms catch far less: linker16's picture
    unbounded, _ = _deficit_and_share(bad, None)
    bounded, _ = _deficit_and_share(bad, 0.02)
    assert bounded <= 2.0 and bounded < unbounded - 0.5
    good = [0.93, 0.93, 0.94]       # the operator's arms catch as often: the most say keeps running
    _, share = _deficit_and_share(good, 0.02)
    assert share > 0.3


def test_say_budget_is_a_spec_field_with_one_clear_error():
    assert parse_mixer_spec("adaptive:say_budget=0.02").say_budget == 0.02
    assert DAIMConfig(mixer="adaptive").say_budget is None
    with pytest.raises(ValueError, match=r"say_budget=1.0; expected a share of catches in \[0, 1\)"):
        DAIMConfig(mixer="adaptive", say_budget=1.0)

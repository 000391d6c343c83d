"""Success-rate statistics against values computed by hand or published."""
import pytest

from lerobot_telecatch.stats import Rate, mcnemar_exact, paired_outcomes, wilson_interval


def test_wilson_interval_known_values():
    assert wilson_interval(50, 100) == pytest.approx((0.4038, 0.5962), abs=1e-4)   # Wilson (1927), z = 1.96
    low, high = wilson_interval(0, 300)
    assert low == 0.0 and high == pytest.approx(3.8415 / (300 + 3.8415), abs=1e-6)  # z^2 / (n + z^2) at 0
    assert wilson_interval(300, 300)[1] == 1.0


def test_rate_reports_its_interval():
    d = Rate(50, 100).as_dict()
    assert d["rate"] == 0.5 and d["trials"] == 100
    assert (d["ci95_low"], d["ci95_high"]) == pytest.approx((0.4038, 0.5962), abs=1e-4)


def test_mcnemar_exact_by_hand():
    assert mcnemar_exact(0, 6) == pytest.approx(2 / 64)              # 2 * P(X <= 0), X ~ Bin(6, 1/2)
    assert mcnemar_exact(1, 9) == pytest.approx(2 * (1 + 10) / 1024)  # 2 * P(X <= 1), X ~ Bin(10, 1/2)
    assert mcnemar_exact(5, 5) == 1.0 and mcnemar_exact(0, 0) == 1.0
    with pytest.raises(ValueError, match="discordant"):
        mcnemar_exact(-1, 2)


def test_paired_outcomes_counts_discordant_throws_only_on_shared_ones():
    first = {("ball", 0): True, ("ball", 1): False, ("cup", 0): True, ("cup", 1): True}
    second = {("ball", 0): True, ("ball", 1): True, ("cup", 0): False, ("vase", 0): True}
    assert paired_outcomes(first, second) == (3, 1, 1)

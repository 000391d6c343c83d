"""Success-rate statistics: every reported rate carries its trial count and a 95% interval."""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

Z95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (well behaved at 0% and 100%)."""
    if trials <= 0:
        return (0.0, 1.0)
    p = successes / trials
    denom = 1 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    # the bound at 0% (100%) is exactly 0 (1); the formula leaves ~1e-17 of round-off there
    low = 0.0 if successes <= 0 else max(0.0, centre - half)
    high = 1.0 if successes >= trials else min(1.0, centre + half)
    return (low, high)


@dataclass(frozen=True)
class Rate:
    successes: int
    trials: int

    @property
    def rate(self) -> float:
        return self.successes / self.trials if self.trials else float("nan")

    @property
    def ci95(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.trials)

    def as_dict(self) -> dict:
        lo, hi = self.ci95
        return {**asdict(self), "rate": self.rate, "ci95_low": lo, "ci95_high": hi}

    def fmt(self) -> str:
        """'86.7% [62.1, 96.3] (13/15)' - percent, Wilson 95% CI, counts."""
        lo, hi = self.ci95
        return f"{100 * self.rate:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}] ({self.successes}/{self.trials})"


def mcnemar_exact(only_first: int, only_second: int) -> float:
    """Two-sided exact McNemar p-value of two methods run on the same throws, from the discordant pairs:
    ``only_first`` throws only the first method caught, ``only_second`` only the second (a binomial test of
    ``min`` of them against Binomial(n, 1/2)); 1.0 when there is no discordant pair."""
    if only_first < 0 or only_second < 0:
        raise ValueError(f"discordant counts must be >= 0, got {only_first}, {only_second}")
    n, k = only_first + only_second, min(only_first, only_second)
    return min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)


def paired_outcomes(first: dict, second: dict) -> tuple[int, int, int]:
    """(shared throws, caught only by ``first``, caught only by ``second``) of two ``{throw: success}`` maps;
    throws missing from either side are left out."""
    shared = [k for k in first if k in second]
    return (len(shared), sum(bool(first[k]) and not second[k] for k in shared),
            sum(bool(second[k]) and not first[k] for k in shared))

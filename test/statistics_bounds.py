"""
Test helper: the acceptance bands of the statistical tests, and the seeds they run with.

Each statistical test is one family of checks on seeded random draws. The family may fail,
without a fault, with probability at most :data:`FAMILY_FALSE_ALARM`: its k checks each take
the Šidák confidence ``(1 - FAMILY_FALSE_ALARM)**(1 / k)`` (exact for independent checks,
and within 1 % of Bonferroni's bound, which holds for any dependence, at these rates). The
suite has 47 such families, each run with two seeds: a change of the random stream turns it
red with probability at most 94 * 1e-4, about 0.9 %, unless something is wrong.

Every statistical test takes the fixture argument ``seed_offset`` (added by conftest.py) and
draws with ``its base seed + seed_offset``. By default two offsets run, 0 and 1000;
``pytest --statistics-seeds N`` runs N of them (0, 1000, ..., 1000 (N - 1)), to sweep seeds.
Not a test module itself.
"""

import math
from typing import List, Tuple

from scipy import stats

#: The probability that one statistical test fails although the model is right.
FAMILY_FALSE_ALARM = 1e-4
#: Seeds of one test differ by this much, so the sweeps of two tests do not meet.
SEED_STRIDE = 1000
#: Seeds each statistical test runs with, unless --statistics-seeds says otherwise.
DEFAULT_SEEDS = 2


def seed_offsets(count: int) -> List[int]:
    """
    Return the offsets added to each statistical test's base seed.

    :param count: how many seeds each test runs with.
    """
    return [SEED_STRIDE * k for k in range(count)]


def check_confidence(checks: int, family: float = FAMILY_FALSE_ALARM) -> float:
    """
    Return the confidence of each of ``checks`` checks for a family false alarm of ``family``.

    :param checks: the number of checks the family makes.
    :param family: the family's false-alarm probability.
    """
    return (1.0 - family) ** (1.0 / checks)


def normal_quantile(confidence: float) -> float:
    """
    Return z with ``P(|Z| <= z) = confidence`` for a standard normal Z.

    :param confidence: the two-sided probability.
    """
    return float(stats.norm.ppf(0.5 + confidence / 2.0))


def deviation_ratio_interval(edf: float, confidence: float) -> Tuple[float, float]:
    """
    Return ``(low, high)`` with ``low <= estimate / true <= high`` at ``confidence``.

    An Allan variance estimate with ``edf`` equivalent degrees of freedom is ``true chi2 /
    edf`` (chi-square with edf degrees of freedom); the deviation is its square root.

    :param edf: the equivalent degrees of freedom.
    :param confidence: the two-sided probability.
    """
    tail = (1.0 - confidence) / 2.0
    return (math.sqrt(stats.chi2.ppf(tail, edf) / edf),
            math.sqrt(stats.chi2.ppf(1.0 - tail, edf) / edf))


def deviation_interval(deviation: float, edf: float,
                       confidence: float) -> Tuple[float, float]:
    """
    Return the interval of true deviations consistent with a measured one at ``confidence``.

    :param deviation: the measured Allan deviation.
    :param edf: its equivalent degrees of freedom.
    :param confidence: the two-sided probability.
    """
    low, high = deviation_ratio_interval(edf, confidence)
    return deviation / high, deviation / low


def correlation_bound(samples: int, confidence: float) -> float:
    """
    Return the bound on |r| of ``samples`` independent normal pairs at ``confidence``.

    Fisher: ``atanh(r) sqrt(samples - 3)`` is standard normal.

    :param samples: the number of pairs.
    :param confidence: the two-sided probability.
    """
    return math.tanh(normal_quantile(confidence) / math.sqrt(samples - 3))

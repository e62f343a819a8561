"""A campaign's leaderboard: per motion and error grade, its estimators ranked by a metric."""

from dataclasses import dataclass
import math
from typing import Any, Dict, List, Sequence, Tuple

from .runs import RunGrid, TIMING_FIELD
from .summary import CampaignSummary

#: The metrics a leaderboard can rank by: the error angle's statistics of one run.
RANKING_METRICS = ('rms_rad', 'max_rad', 'final_rad', 'tilt_rms_rad', 'yaw_rms_rad')
#: The metric ranked by default.
DEFAULT_RANKING_METRIC = 'rms_rad'
#: Significant digits of the means compared: means equal to these share a rank, so no
#: rounding error of the last bits (two integrators equal in exact arithmetic) picks a winner.
SIGNIFICANT = 3


@dataclass(frozen=True)
class Standing:
    """
    One estimator's place on a board: the ranked metric over its runs (one per seed).

    :param rank: 1 for the smallest mean; means equal to :data:`SIGNIFICANT` digits share a
        rank.
    :param estimator: its name in the campaign.
    :param runs: the runs (seeds) it is averaged over.
    :param mean: the metric's mean over the runs.
    :param std: its sample standard deviation over the runs (NaN with one run).
    :param ci_low: the low bound of the mean's 95 % Student-t interval.
    :param ci_high: its high bound.
    :param median: the metric's median over the runs.
    :param tilt_rms: the tilt RMS error's mean over the runs, rad.
    :param yaw_rms: the yaw RMS error's mean over the runs, rad.
    """

    rank: int
    estimator: str
    runs: int
    mean: float
    std: float
    ci_low: float
    ci_high: float
    median: float
    tilt_rms: float
    yaw_rms: float

    @property
    def winner(self) -> bool:
        """Return whether it is first on its board."""
        return self.rank == 1


@dataclass(frozen=True)
class Board:
    """
    The estimators of one motion, grade (timing) and duration, best first.

    :param motion: the motion's name.
    :param grade: the error grade's name.
    :param timing: the sensor timing's name, or ``''`` in a campaign without timings.
    :param duration_s: the runs' duration, s.
    :param standings: best first (by the mean to :data:`SIGNIFICANT` digits, then name).
    """

    motion: str
    grade: str
    timing: str
    duration_s: float
    standings: Tuple[Standing, ...]

    def condition(self, durations: int) -> str:
        """
        Return what the board is of besides its motion: grade, timing, duration.

        :param durations: the campaign's number of durations (one: not named).
        """
        parts = [self.grade] + ([self.timing] if self.timing else [])
        if durations > 1:
            parts.append(f'{self.duration_s:g} s')
        return ' / '.join(parts)


def rank_boards(summary: CampaignSummary, runs: RunGrid,
                metric: str = DEFAULT_RANKING_METRIC) -> List[Board]:
    """
    Return one board per motion × grade × timing × duration, in the campaign's order.

    :param summary: the campaign's completed runs.
    :param runs: the campaign's runs (their order of motions, grades, timings, durations).
    :param metric: one of :data:`RANKING_METRICS`.
    """
    by_condition: Dict[Tuple[Any, ...], List[Dict[str, Any]]] = {}
    for row in summary.table():
        condition = (row['motion'], row['grade'], row.get(TIMING_FIELD, ''), row['duration_s'])
        by_condition.setdefault(condition, []).append(row)
    boards = []
    for motion in runs.motions:
        for grade in runs.grades:
            for timing in runs.timings:
                for duration in runs.durations:
                    condition = (motion.name, grade.name,
                                 '' if timing is None else timing.name, duration)
                    rows = by_condition.get(condition, [])
                    boards.append(Board(motion=motion.name, grade=grade.name,
                                        timing=condition[2], duration_s=duration,
                                        standings=_standings(rows, metric)))
    return boards


def rounded(value: float) -> float:
    """
    Return a number rounded to :data:`SIGNIFICANT` significant digits (NaN as it is).

    :param value: the number.
    """
    return value if math.isnan(value) else float(f'{value:.{SIGNIFICANT - 1}e}')


def _standings(rows: Sequence[Dict[str, Any]], metric: str) -> Tuple[Standing, ...]:
    """Rank the summary rows of one board: by the rounded mean (NaN last), then name."""
    def order(row: Dict[str, Any]) -> Tuple[bool, float, str]:
        mean = rounded(row[f'{metric}_mean'])
        return (math.isnan(mean), 0.0 if math.isnan(mean) else mean, row['estimator'])

    ranked = sorted(rows, key=order)
    standings = []
    for row in ranked:
        mean = rounded(row[f'{metric}_mean'])
        better = sum(1 for other in ranked if rounded(other[f'{metric}_mean']) < mean)
        standings.append(Standing(
            rank=better + 1, estimator=row['estimator'], runs=row['runs'],
            mean=row[f'{metric}_mean'], std=row[f'{metric}_std'],
            ci_low=row[f'{metric}_ci_low'], ci_high=row[f'{metric}_ci_high'],
            median=row[f'{metric}_p50'], tilt_rms=row['tilt_rms_rad_mean'],
            yaw_rms=row['yaw_rms_rad_mean']))
    return tuple(standings)


def wins(boards: Sequence[Board]) -> List[Tuple[str, int]]:
    """
    Return each estimator that wins some board and how many, most first (then by name).

    :param boards: the boards.
    """
    counts: Dict[str, int] = {}
    for board in boards:
        for standing in board.standings:
            if standing.winner:
                counts[standing.estimator] = counts.get(standing.estimator, 0) + 1
    return sorted(counts.items(), key=lambda item: (-item[1], item[0]))

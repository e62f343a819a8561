"""
What the driver delivers: drops, duplicates and FIFO bursts, against independent computations.

The drop chain and the duplicates are regenerated here from the documented layout of their
streams and run sample by sample in Python; the read times are computed with Python integers.
The rates are checked against the laws they are configured with (chi-square and normal tests
of the stationary drop rate, the transitions, the runs and the duplicates, each family at the
false-alarm rate of statistics_bounds.py, with its base seed + ``seed_offset``).
"""

import math

import numpy
import pytest
from quat_ref_node.core.errors import ParameterError
from quat_ref_node.core.imu.clock import SensorClock
from quat_ref_node.core.imu.delivery import Delivery, DeliveryPlan
from scipy import stats
from statistics_bounds import check_confidence, normal_quantile

DT_NS = 10_000_000
FIELDS = ('samples', 'delivery_ns', 'duplicate', 'dropped_before', 'burst_position')


def clock_instants(count: int, seed: int = 3) -> numpy.ndarray:
    """
    Return tau_1 ... tau_count of a clock with an offset, a frequency error and jitter.

    :param count: the number of samples.
    :param seed: the clock's seed.
    """
    clock = SensorClock(DT_NS, offset_ns=-2_500_000, frequency_error_ppm=-37.25,
                        jitter_ns=20_000.0, seed=seed)
    return clock.instants(1, count, clock.initial_state())[0]


def planned(delivery: Delivery, instants: numpy.ndarray, block_sizes=None):
    """
    Return the plans' arrays joined, the bursts and drops summed, and the final state.

    :param delivery: the delivery.
    :param instants: tau_1 ... tau_N.
    :param block_sizes: sizes summing to N (zeros allowed), or None for one block.
    """
    state = delivery.initial_state()
    parts = {name: [] for name in FIELDS}
    bursts = drops = 0
    first = 1
    for size in block_sizes or [instants.size]:
        plan, state = delivery.plan(first, instants[first - 1:first - 1 + size], state)
        assert isinstance(plan, DeliveryPlan) and (plan.first, plan.count) == (first, size)
        for name in FIELDS:
            parts[name].append(getattr(plan, name))
        bursts += plan.bursts
        drops += plan.drops
        first += size
    assert first == instants.size + 1
    return {name: numpy.concatenate(parts[name]) for name in FIELDS}, bursts, drops, state


def stream_uniforms(seed: int, term: int, count: int) -> list:
    """
    Return the uniforms of samples 0 ... count-1 of a delivery stream, from the layout.

    Philox4x64-10 keyed by (seed, 5 << 32 | term << 16), sample n owning word n, the word w
    mapped to ((w >> 12) + 1/2) 2**-52.

    :param seed: the delivery's seed.
    :param term: the term's code (13 drop, 14 duplicate).
    :param count: the number of samples.
    """
    key = numpy.array([seed, 5 << 32 | term << 16], dtype=numpy.uint64)
    words = numpy.random.Philox(key=key).random_raw(count)
    return [((int(word) >> 12) + 0.5) / 2**52 for word in words]


def expected_messages(p: float, run: float, q: float, seed: int, count: int):
    """
    Return the dropped samples and the (sample, duplicate, dropped before) of each message.

    The chain of the docs: sample 0 dropped if u_0 < p, then sample n if u_n < a after a kept
    sample and u_n < b after a dropped one, a = p / (L (1 - p)), b = 1 - 1/L; a kept sample
    twice if its duplicate uniform is below q.

    :param p: the drop probability.
    :param run: the mean drop run L.
    :param q: the duplicate probability.
    :param seed: the seed.
    :param count: the number of samples.
    """
    after_kept, after_dropped = p / (run * (1 - p)), 1 - 1 / run
    drop_u = stream_uniforms(seed, 13, count + 1)
    duplicate_u = stream_uniforms(seed, 14, count + 1)
    dropped = drop_u[0] < p
    lost, messages, gap = [], [], 0
    for n in range(1, count + 1):
        dropped = drop_u[n] < (after_dropped if dropped else after_kept)
        if dropped:
            lost.append(n)
            gap += 1
            continue
        messages.append((n, False, gap))
        if duplicate_u[n] < q:
            messages.append((n, True, 0))
        gap = 0
    return lost, messages, gap


def test_the_ideal_delivery_is_the_identity():
    """Every sample once, at its own instant, in order: nothing dropped, doubled or buffered."""
    instants = clock_instants(5000)
    for delivery in (Delivery(), Delivery(seed=99, drop_run_mean=40.0)):
        assert delivery.ideal
        found, bursts, drops, state = planned(delivery, instants, [1, 2999, 0, 2000])
        assert numpy.array_equal(found['samples'], numpy.arange(1, 5001))
        assert numpy.array_equal(found['delivery_ns'], instants)
        assert not found['duplicate'].any()
        assert not found['dropped_before'].any() and not found['burst_position'].any()
        assert bursts == drops == state.pending_drops == 0
        assert all(found[name].dtype == numpy.int64 for name in FIELDS if name != 'duplicate')
    assert not Delivery(duplicate_probability=1e-9).ideal
    assert not Delivery(read_period_ns=DT_NS).ideal


@pytest.mark.parametrize('p, run, q', [(0.2, 3.5, 0.1), (0.45, 1.1, 0.0), (0.5, 1.0, 0.7),
                                       (0.01, 1000.0, 1.0)])
def test_the_messages_are_the_documented_chain_of_the_draws(p, run, q):
    """
    Each kept sample once (twice if duplicated), in order; the dropped ones exactly the truth.

    The chain regenerated and run sample by sample here; (0.45, 1.1) is anti-correlated (less
    than the independent 1 / (1 - p)), (0.5, 1.0) never drops two in a row.
    """
    count, seed = 20_000, 17
    lost, messages, pending = expected_messages(p, run, q, seed, count)
    delivery = Delivery(drop_probability=p, drop_run_mean=run, duplicate_probability=q,
                        seed=seed)
    found, _, drops, state = planned(delivery, clock_instants(count), [7000, 13000])
    assert list(zip(found['samples'].tolist(), found['duplicate'].tolist(),
                    found['dropped_before'].tolist())) == messages
    plan, _ = delivery.plan(1, clock_instants(count), delivery.initial_state())
    assert plan.dropped_samples.tolist() == lost
    assert drops == plan.drops == len(lost) and plan.duplicates == sum(m[1] for m in messages)
    assert state.pending_drops == pending
    assert sum(found['dropped_before']) + pending == len(lost)
    if run == 1.0:
        assert not any(numpy.diff(lost) == 1)


def test_the_chain_starts_in_its_stationary_law():
    """Sample 0's state, before sample 1, is u_0 < p of the drop stream: dropped with rate p."""
    p = 0.3
    starts = [Delivery(drop_probability=p, drop_run_mean=4.0, seed=seed).initial_state()
              for seed in range(200)]
    expected = [stream_uniforms(seed, 13, 1)[0] < p for seed in range(200)]
    assert [state.dropped for state in starts] == expected and 40 < sum(expected) < 80
    assert all((state.next_sample, state.pending_drops, state.last_delivery_ns)
               == (1, 0, None) for state in starts)


def drop_mask(delivery: Delivery, count: int) -> numpy.ndarray:
    """
    Return whether each of samples 1 ... count is dropped, from one plan.

    :param delivery: the delivery.
    :param count: the number of samples.
    """
    instants = DT_NS * numpy.arange(1, count + 1, dtype=numpy.int64)
    plan, _ = delivery.plan(1, instants, delivery.initial_state())
    dropped = numpy.ones(count, dtype=bool)
    dropped[plan.samples - 1] = False
    return dropped


def complete_runs(dropped: numpy.ndarray) -> numpy.ndarray:
    """
    Return the lengths of the runs of drops that neither start at the first nor end at the last.

    :param dropped: the drop mask.
    """
    edges = numpy.diff(numpy.concatenate(([0], dropped.astype(int), [0])))
    starts, ends = numpy.flatnonzero(edges == 1), numpy.flatnonzero(edges == -1)
    inside = (starts > 0) & (ends < dropped.size)
    return (ends - starts)[inside]


def binomial_z(successes: int, trials: int, probability: float) -> float:
    """
    Return the normal score of a binomial count.

    :param successes: the count.
    :param trials: the trials.
    :param probability: the probability of each.
    """
    return (successes - trials * probability) / math.sqrt(trials * probability
                                                          * (1 - probability))


DROP_CASES = [(0.05, 3.0), (0.3, 1.2), (0.5, 20.0)]


def test_drops_have_the_configured_rate_transitions_and_runs(seed_offset):
    """
    Per case, four checks of 200 000 samples against the Gilbert chain's closed forms.

    - the drop count against N p, its variance p (1 - p) (N + 2 sum_k (N - k) lambda**k),
      lambda = b - a (the chain starts stationary);
    - the transitions after kept and after dropped samples: Pearson's chi-square, 2 dof, of
      Bernoulli(a) and Bernoulli(b) counts;
    - the complete runs' lengths against the geometric law of mean L: chi-square over the
      bins 1, 2, ... with at least 20 runs expected in the last (its tail);
    - their mean against L, variance L (L - 1) per run.
    """
    count = 200_000
    confidence = check_confidence(4 * len(DROP_CASES))
    z_bound = normal_quantile(confidence)
    for case, (p, run) in enumerate(DROP_CASES):
        dropped = drop_mask(Delivery(drop_probability=p, drop_run_mean=run,
                                     seed=51 + case + seed_offset), count)
        a, b = p / (run * (1 - p)), 1 - 1 / run
        lag = b - a
        k = numpy.arange(1, count)
        variance = p * (1 - p) * (count + 2 * numpy.sum((count - k) * lag**k))
        rate_z = (dropped.sum() - count * p) / math.sqrt(variance)
        assert abs(rate_z) < z_bound, (p, run, rate_z)

        before, after = dropped[:-1], dropped[1:]
        transitions = sum(binomial_z(int(after[before == state].sum()),
                                     int((before == state).sum()), chance)**2
                          for state, chance in ((False, a), (True, b)))
        assert transitions < stats.chi2.ppf(confidence, 2), (p, run, transitions)

        lengths = complete_runs(dropped)
        bins = 1 + int(math.log(20 / lengths.size) / math.log(b))
        expected = lengths.size * numpy.array([b**(n - 1) * (1 - b) for n in range(1, bins)]
                                              + [b**(bins - 1)])
        observed = numpy.bincount(numpy.minimum(lengths, bins), minlength=bins + 1)[1:]
        fit = float(numpy.sum((observed - expected)**2 / expected))
        assert fit < stats.chi2.ppf(confidence, bins - 1), (p, run, fit, bins)

        mean_z = (lengths.mean() - run) / math.sqrt(run * (run - 1) / lengths.size)
        assert abs(mean_z) < z_bound, (p, run, lengths.mean())


DUPLICATE_CASES = [0.02, 0.4]


def test_duplicates_have_the_configured_rate_after_drops_and_not(seed_offset):
    """
    Per rate q, the kept samples handed over twice: Binomial(q) after a drop and after none.

    200 000 samples with drops (p = 0.2, L = 2) and the normal score of each count, so a
    duplicate neither depends on the drops nor is drawn from their stream.
    """
    count = 200_000
    z_bound = normal_quantile(check_confidence(2 * len(DUPLICATE_CASES)))
    instants = DT_NS * numpy.arange(1, count + 1, dtype=numpy.int64)
    for case, q in enumerate(DUPLICATE_CASES):
        delivery = Delivery(drop_probability=0.2, drop_run_mean=2.0, duplicate_probability=q,
                            seed=71 + case + seed_offset)
        plan, _ = delivery.plan(1, instants, delivery.initial_state())
        originals = numpy.flatnonzero(~plan.duplicate)
        doubled = numpy.zeros(originals.size, dtype=bool)
        doubled[:-1] = plan.duplicate[originals[:-1] + 1]
        doubled[-1] = plan.duplicate.size > originals[-1] + 1
        after_drop = plan.dropped_before[originals] > 0
        assert plan.duplicates == doubled.sum()
        for group in (after_drop, ~after_drop):
            z = binomial_z(int(doubled[group].sum()), int(group.sum()), q)
            assert abs(z) < z_bound, (q, z)


def read_time(instant: int, period: int, phase: int) -> int:
    """
    Return the first read at or after ``instant``: the smallest phase + r period >= instant.

    :param instant: a true instant, ns.
    :param period: the read period, ns.
    :param phase: read 0's instant, ns.
    """
    reads = -((phase - instant) // period)  # ceil((instant - phase) / period)
    return phase + reads * period


@pytest.mark.parametrize('period, phase', [(4 * DT_NS + 1234, 777), (DT_NS // 3, 5),
                                           (45 * DT_NS // 10, 45 * DT_NS // 10 - 1)])
def test_every_sample_of_a_burst_is_handed_over_at_its_read_time(period, phase):
    """
    Each message at the first read at or after its instant, in order, across blocks.

    The positions count the messages of each read across blocks, the bursts are the distinct
    read times, and the kept samples are all there, duplicates once more.
    """
    count, seed = 6000, 23
    instants = clock_instants(count)
    delivery = Delivery(drop_probability=0.1, drop_run_mean=2.0, duplicate_probability=0.05,
                        read_period_ns=period, read_phase_ns=phase,
                        burst_stamps_read_time=True, seed=seed)
    found, bursts, _, state = planned(delivery, instants, [1000, 1, 3, 1996, 0, 3000])
    _, messages, _ = expected_messages(0.1, 2.0, 0.05, seed, count)
    assert found['samples'].tolist() == [sample for sample, _, _ in messages]
    times = [read_time(int(instants[n - 1]), period, phase) for n in found['samples']]
    assert found['delivery_ns'].tolist() == times
    positions, seen = [], {}
    for time in times:
        positions.append(seen.get(time, 0))
        seen[time] = positions[-1] + 1
    assert found['burst_position'].tolist() == positions
    assert bursts == len(seen) and state.last_delivery_ns == times[-1]
    assert all(numpy.diff(found['delivery_ns']) >= 0)
    if period > DT_NS:
        assert max(positions) >= 3  # bursts of several samples
    plan, _ = delivery.plan(1, instants[:10], delivery.initial_state())
    assert plan.burst_stamps_read_time


def test_a_read_grid_of_whole_periods_hands_over_the_samples_in_fours():
    """The ideal clock read every 4 dt at phase 0: sample n at the next multiple of 4 dt."""
    instants = DT_NS * numpy.arange(1, 4001, dtype=numpy.int64)
    delivery = Delivery(read_period_ns=4 * DT_NS)
    found, bursts, _, _ = planned(delivery, instants, [1, 2, 997, 3000])
    n = numpy.arange(1, 4001)
    assert numpy.array_equal(found['delivery_ns'], DT_NS * 4 * ((n + 3) // 4))
    assert numpy.array_equal(found['burst_position'], (n - 1) % 4)
    assert bursts == 1000


def test_burst_sizes_follow_the_configured_rates(seed_offset):
    """
    Independent drops and duplicates read every 4 dt: each read's messages are exactly counted.

    With L = 1 / (1 - p) the drops are independent, so the reads are: read r hands over the
    kept of samples 4r - 3 ... 4r, each twice with probability q, P(m messages) = sum_j
    C(4, j) (1 - p)**j p**(4 - j) C(j, m - j) q**(m - j) (1 - q)**(2j - m). Pearson's
    chi-square over m = 0 ... 8 of 50 000 reads; the bursts are the reads with a message.
    """
    p, q, reads = 0.3, 0.2, 50_000
    instants = DT_NS * numpy.arange(1, 4 * reads + 1, dtype=numpy.int64)
    delivery = Delivery(drop_probability=p, drop_run_mean=1 / (1 - p), duplicate_probability=q,
                        read_period_ns=4 * DT_NS, read_phase_ns=DT_NS // 2,
                        seed=91 + seed_offset)
    plan, _ = delivery.plan(1, instants, delivery.initial_state())
    read = (plan.delivery_ns - DT_NS // 2) // (4 * DT_NS)
    sizes = numpy.bincount(numpy.bincount(read - 1, minlength=reads), minlength=9)
    expected = reads * numpy.array([
        sum(math.comb(4, j) * (1 - p)**j * p**(4 - j) * math.comb(j, m - j) * q**(m - j)
            * (1 - q)**(2 * j - m) for j in range(5) if 0 <= m - j <= j) for m in range(9)])
    assert sizes.size == 9 and plan.bursts == reads - sizes[0]
    statistic = float(numpy.sum((sizes - expected)**2 / expected))
    assert statistic < stats.chi2.ppf(check_confidence(1), 8), (statistic, sizes.tolist())


def full_delivery(seed: int = 5) -> Delivery:
    """Return a delivery with every part on."""
    return Delivery(drop_probability=0.15, drop_run_mean=2.5, duplicate_probability=0.1,
                    read_period_ns=3 * DT_NS + 17, read_phase_ns=4321, seed=seed)


def test_any_block_partition_gives_the_same_bits():
    """Random partitions (empty blocks too) and one sample per block: the same arrays, state."""
    count = 6000
    instants = clock_instants(count)
    delivery = full_delivery()
    reference = planned(delivery, instants)
    random = numpy.random.default_rng(21)
    for _ in range(5):
        cuts = numpy.sort(random.choice(numpy.arange(0, count + 1), 14))
        sizes = numpy.diff(numpy.concatenate(([0], cuts, [count]))).tolist()
        found, bursts, drops, state = planned(delivery, instants, sizes)
        assert all(numpy.array_equal(found[name], reference[0][name]) for name in FIELDS)
        assert (bursts, drops, state) == reference[1:]
    short = planned(delivery, instants[:300])
    found, bursts, drops, state = planned(delivery, instants[:300], [1] * 300)
    assert all(numpy.array_equal(found[name], short[0][name]) for name in FIELDS)
    assert (bursts, drops, state) == short[1:]


@pytest.mark.parametrize('fields, name, allowed', [
    ({'drop_probability': 0.6}, 'drop_probability', r'a finite real number in \[0.0, 0.5\]'),
    ({'drop_probability': math.nan}, 'drop_probability',
     r'a finite real number in \[0.0, 0.5\]'),
    ({'drop_run_mean': 0.5}, 'drop_run_mean',
     r'a finite real number in \[1.0, 1000000.0\] samples'),
    ({'duplicate_probability': -0.01}, 'duplicate_probability',
     r'a finite real number in \[0.0, 1.0\]'),
    ({'read_period_ns': 1.0e7}, 'read_period_ns',
     r'an integer in \[0, 1000000000000000\] ns \(0: no FIFO\)'),
    ({'read_period_ns': 100, 'read_phase_ns': 100}, 'read_phase_ns',
     r'an integer in \[0, 99\] ns \(below read_period_ns = 100\)'),
    ({'read_phase_ns': 1}, 'read_phase_ns',
     r'an integer in \[0, 0\] ns \(below read_period_ns = 0\)'),
    ({'read_period_ns': 100, 'burst_stamps_read_time': 1}, 'burst_stamps_read_time',
     'True or False'),
    ({'burst_stamps_read_time': True}, 'burst_stamps_read_time',
     r'False without a FIFO \(read_period_ns = 0\)'),
    ({'seed': 2**63}, 'seed', r'an integer in \[0, 9223372036854775807\]'),
])
def test_bad_parameters_are_refused_by_name_and_range(fields, name, allowed):
    """Each field's bad value: one line naming it, quoting the value, stating the range."""
    with pytest.raises(ParameterError, match=rf"^parameter '{name}' = .* is invalid; "
                       rf'expected {allowed}$') as raised:
        Delivery(**fields)
    assert repr(fields[name]) in str(raised.value)


def test_bad_blocks_are_refused():
    """A block off the state, instants not int64 or not increasing, or before the last block."""
    delivery = full_delivery()
    state = delivery.initial_state()
    instants = DT_NS * numpy.arange(1, 11, dtype=numpy.int64)
    with pytest.raises(ParameterError, match=r"^parameter 'first sample' = 2 is invalid; "
                       'expected 1: the sample after the last block$'):
        delivery.plan(2, instants, state)
    for bad in (instants.astype(float), instants.reshape(2, 5), instants.tolist()):
        with pytest.raises(ParameterError, match=r"(?s)^parameter 'instants_ns' = .* is "
                           'invalid; expected a 1-D int64 array of true ns$'):
            delivery.plan(1, bad, state)
    backwards = instants.copy()
    backwards[6] = backwards[5]
    with pytest.raises(ParameterError, match=r"^parameter 'instants_ns\[6\]' = 60000000 is "
                       r'invalid; expected an instant after instants_ns\[5\] = 60000000 ns: '
                       'the instants increase$'):
        delivery.plan(1, backwards, state)
    _, state = delivery.plan(1, instants, state)
    with pytest.raises(ParameterError, match=r"(?s)^parameter 'instants_ns' = .* is invalid; "
                       'expected instants after those of the last block, whose last message '
                       'was delivered at [0-9]+ ns$'):
        delivery.plan(11, instants, state)

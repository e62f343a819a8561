"""
Speed of the IMU error model (issue 10), all measured in one run.

Ticks per second of the measured-IMU stream's sensor-error stage on blocks of exact ticks
(gyro and accelerometer, gravity on), for the full ``tactical`` preset (scale and
misalignment, bias instability as 4 Gauss-Markov processes per sensor, rate random walk, white
noise, saturation, delta quantization) and for white noise plus a fixed bias alone, each
against a naive per-tick Python loop of the same model (per-tick draws from the same
counter-based streams, float recursions, an integer quantizer) timed on a subset of ticks and
extrapolated. Only the error model is timed (the stream reads ticks computed beforehand), not
the exact truth. Targets: >= 300,000 ticks/s for the full preset, >= 1,000,000 for white noise
and bias. The node with the ``consumer`` model at 1 kHz (every tick, CPU <= 15 %) is measured
by bench/node.py, beside the node without errors.

Run: .venv/bin/python bench/errors.py [--ticks N] [--naive-ticks N] [--block N]
"""

import argparse
from dataclasses import dataclass
import math
import os
import platform
import time
from typing import Dict, List, Tuple

import numpy
from quat_ref_node.core import compute_block, make_model, TickBlock, Timebase
from quat_ref_node.core.imu.draws import stream_number, tick_normals
from quat_ref_node.core.imu.error_model import (error_model_spec, ErrorModelSpec, ImuErrorModel,
                                                preset)
from quat_ref_node.core.imu.random_stages import gauss_markov_constants, random_walk_constants
from quat_ref_node.core.imu.readout_stages import SUB_LSB_BITS
from quat_ref_node.core.imu.stream import ImuStream, SensorErrors
from quat_ref_node.core.motion.models import STANDARD_GRAVITY
import scipy
from tables import table

DT_NS = 1_000_000  # 1 kHz
TARGETS = {'tactical preset (all terms)': 3.0e5, 'white noise + fixed bias': 1.0e6}
PARAMETERS = {'k1': 0.015, 'k2': 0.025, 'k3': 0.03, 'eta': 0.6, 'xi': 0.8}


def specs() -> Dict[str, ErrorModelSpec]:
    """Return the benchmarked error models by label."""
    tactical = preset('tactical', seed=1)
    white = error_model_spec('custom', 1, gyro={
        'noise_density': tactical.gyro.noise_density, 'bias': 1e-4},
        accel={'noise_density': tactical.accel.noise_density, 'bias': 0.01})
    return {'tactical preset (all terms)': tactical, 'white noise + fixed bias': white}


@dataclass(frozen=True)
class RecordedTruth:
    """
    A truth source that cuts its blocks out of ticks computed once: only the stages are timed.

    :param timebase: the tick timing.
    :param ticks: ticks 1 ... N, computed beforehand.
    """

    timebase: Timebase
    ticks: TickBlock

    def initial(self) -> TickBlock:
        """Return nothing: the benchmark reads no tick 0."""
        raise NotImplementedError('the benchmark starts at tick 1')

    def block(self, first: int, count: int) -> TickBlock:
        """Return ticks ``first ... first+count-1`` as views of the recorded ones."""
        rows = slice(first - 1, first - 1 + count)
        whole = self.ticks
        return TickBlock(first, whole.stamps_ns[rows], whole.increments[rows],
                         whole.rates[rows], whole.quaternions[rows],
                         whole.specific_force[rows])


def vectorized_seconds(model: ImuErrorModel, truth: RecordedTruth, ticks: int,
                       block: int) -> float:
    """
    Return the seconds the measured-IMU stream takes over ``ticks`` ticks (truth excluded).

    :param model: the error model, the stream's one stage.
    :param truth: the recorded exact ticks.
    :param ticks: the number of ticks.
    :param block: the block size.
    """
    stream = ImuStream(truth, [SensorErrors(model)])
    start = time.perf_counter()
    for _ in stream.blocks(1, ticks, block):
        pass
    return time.perf_counter() - start


class NaiveSensor:
    """One sensor's error model as a plain per-tick Python loop."""

    def __init__(self, model: ImuErrorModel, sensor: str, dt: float) -> None:
        """
        Take the terms and drawn constants of one sensor of ``model``.

        :param model: the vectorized model (for its spec and realised constants).
        :param sensor: ``'gyro'`` or ``'accel'``.
        :param dt: the tick length, s.
        """
        spec, realised = getattr(model.spec, sensor), model.realised[sensor]
        self.seed, self.sensor, self.dt, self.spec = model.spec.seed, sensor, dt, spec
        self.error = [[realised.scale_factor[i] if i == j else realised.misalignment[i][j]
                       for j in range(3)] for i in range(3)]  # T - I
        self.bias = [b + t for b, t in zip(spec.bias, realised.turn_on_bias)]
        self.processes = []  # (stream, constants, beta)
        for k, (process, beta) in enumerate(zip(spec.flicker_processes(),
                                                realised.bias_instability_initial)):
            self.processes.append((stream_number(sensor, 'bias_instability', k),
                                   gauss_markov_constants(process.sigma, process.tau, dt),
                                   list(beta)))
        if any(spec.random_walk):
            self.processes.append((stream_number(sensor, 'random_walk'),
                                   random_walk_constants(spec.random_walk, dt), [0.0] * 3))
        self.white = [n * math.sqrt(dt) for n in spec.noise_density]
        self.accumulator = [0, 0, 0]  # delta quantizer, 2**-40 LSB, exact Python ints
        self.count = [0, 0, 0]

    def tick(self, n: int, u: List[float]) -> List[float]:
        """
        Return the measured increments of tick ``n`` for the exact increments ``u``.

        :param n: the tick index.
        :param u: the exact increments of the tick.
        """
        y = [u[i] + sum(self.error[i][j] * u[j] for j in range(3)) + self.dt * self.bias[i]
             for i in range(3)]
        for stream, constants, beta in self.processes:
            z = tick_normals(self.seed, stream, n, 1, 6)[0].tolist()
            for i in range(3):
                w = constants.l11[i] * z[i]
                v = constants.l21[i] * z[i] + constants.l22[i] * z[3 + i]
                y[i] += constants.carry[i] * beta[i] + v
                beta[i] = constants.decay[i] * beta[i] + w
        if any(self.white):
            z = tick_normals(self.seed, stream_number(self.sensor, 'white_noise'), n, 1, 3)[0]
            y = [y[i] + self.white[i] * float(z[i]) for i in range(3)]
        for i, limit in enumerate(self.spec.range):
            if limit > 0.0:
                y[i] = max(-limit * self.dt, min(limit * self.dt, y[i]))
        if self.spec.quantization == 'delta':
            for i, quantum in enumerate(self.spec.quantum):
                self.accumulator[i] += round(y[i] / quantum * 2**SUB_LSB_BITS)
                count = (self.accumulator[i] + 2**(SUB_LSB_BITS - 1)) >> SUB_LSB_BITS
                y[i] = (count - self.count[i]) * quantum
                self.count[i] = count
        return y


def exact_ticks(timebase: Timebase, ticks: int) -> TickBlock:
    """
    Return the exact ticks 1 ... ``ticks`` of the benchmark's motion, gravity on.

    :param timebase: the tick timing.
    :param ticks: the number of ticks.
    """
    return compute_block(make_model('three_frequency', PARAMETERS), timebase, 1, ticks,
                         STANDARD_GRAVITY)


def naive_seconds(model: ImuErrorModel, timebase: Timebase, ticks: int
                  ) -> Tuple[float, float]:
    """
    Return (seconds of the naive loop over ``ticks`` ticks, largest difference from the model).

    :param model: the vectorized model, whose terms the loop reproduces.
    :param timebase: the tick timing.
    :param ticks: the number of ticks.
    """
    truth = exact_ticks(timebase, ticks)
    dt = timebase.dt
    gyro, accel = NaiveSensor(model, 'gyro', dt), NaiveSensor(model, 'accel', dt)
    increments = truth.increments.tolist()
    velocities = (truth.specific_force * dt).tolist()
    start = time.perf_counter()
    rows = [(gyro.tick(n, increments[n - 1]), accel.tick(n, velocities[n - 1]))
            for n in range(1, ticks + 1)]
    seconds = time.perf_counter() - start
    measured = next(ImuStream(RecordedTruth(timebase, truth), [SensorErrors(model)]).blocks(
        1, ticks, ticks)).measured
    difference = max(
        float(numpy.max(numpy.abs(numpy.array([row[0] for row in rows])
                                  - measured.measured_increments))),
        float(numpy.max(numpy.abs(numpy.array([row[1] for row in rows])
                                  - measured.measured_velocity_increments))))
    return seconds, difference


def machine_condition() -> str:
    """Return the CPU, the cores this process may use, the load and the library versions."""
    cpu = platform.processor() or platform.machine()
    try:
        with open('/proc/cpuinfo') as info:
            cpu = next(line.split(':', 1)[1].strip() for line in info
                       if line.startswith('model name'))
    except (OSError, StopIteration):
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity') else '?'
    load = ', '.join(f'{value:.2f}' for value in os.getloadavg())
    return (f'{cpu}; {os.cpu_count()} cores, {usable} usable; load average {load} (1, 5, '
            f'15 min); Python {platform.python_version()}, numpy {numpy.__version__}, '
            f'scipy {scipy.__version__}')


def main() -> int:
    """Run the benchmark and print its table; return the exit status."""
    parser = argparse.ArgumentParser(
        description='Speed (ticks/s) of the IMU error model, vectorized vs a naive per-tick '
                    'loop, for the tactical preset and for white noise plus bias.')
    parser.add_argument('--ticks', type=int, default=1_000_000, metavar='N',
                        help='ticks for the vectorized figures (default: %(default)s)')
    parser.add_argument('--naive-ticks', type=int, default=2_000, metavar='N',
                        help='ticks actually run by the naive loop, then extrapolated '
                             '(default: %(default)s)')
    parser.add_argument('--block', type=int, default=65_536, metavar='N',
                        help='ticks per block (default: %(default)s)')
    args = parser.parse_args()
    timebase = Timebase(DT_NS)
    print(f'Machine: {machine_condition()}')
    print(f'dt = {DT_NS / 1e6:g} ms, gyro and accelerometer, blocks of {args.block:,}; '
          f'only the error model is timed\n')
    rows = [('error model', 'method', 'seconds', 'ticks/s', 'vs naive', 'target')]
    notes = []
    truth = RecordedTruth(timebase, exact_ticks(timebase, args.ticks))
    for label, spec in specs().items():
        model = ImuErrorModel(spec, timebase)
        vectorized_seconds(model, truth, 1000, args.block)  # warm up
        fast = min(vectorized_seconds(model, truth, args.ticks, args.block)
                   for _ in range(3))
        slow, difference = naive_seconds(model, timebase, args.naive_ticks)
        slow *= args.ticks / args.naive_ticks
        rate = args.ticks / fast
        verdict = 'met' if rate >= TARGETS[label] else 'NOT met'
        rows.append((label, 'ImuStream, errors stage (best of 3)', f'{fast:.3f}', f'{rate:,.0f}',
                     f'{slow / fast:.0f}x', f'{TARGETS[label]:,.0f}: {verdict}'))
        rows.append(('', f'naive loop (run {args.naive_ticks:,}, extrapolated)',
                     f'{slow:.1f}', f'{args.ticks / slow:,.0f}', '1x', ''))
        notes.append(f'{label}: naive loop and model differ by at most {difference:.1e} '
                     f'(rad or m/s per tick)')
        print(f'{label}: {len(model.stages)} stages: '
              + ', '.join(f'{stage.sensor}.{stage.name}' for stage in model.stages))
    print(f'\nSpeed, {args.ticks:,} ticks:')
    print(table(rows))
    print('\n'.join(notes))
    print(f'load average after: {", ".join(f"{v:.2f}" for v in os.getloadavg())}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())

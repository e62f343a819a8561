"""
The timing's fields and presets as plain data, for the parameter table and the parser.

No numpy or scipy here: the ``quat_ref`` parser and the parameter table read these names
without loading the timing itself (:mod:`.timing`, whose stamps' fit needs scipy).
"""

from typing import Any, Callable, Dict

#: The one seed of every timing draw (the clock's jitter and drift, the arrival latency, the
#: drops and duplicates: each its own stream, docs/timing.md).
SEED_NAME = 'seed'
#: Every field a user sets, by name: the part it belongs to and its meaning, with its unit and
#: range (docs/timing.md §2, §7, §8).
TIMING_FIELDS: Dict[str, str] = {
    'offset_ns': 'clock',
    'frequency_error_ppm': 'clock',
    'drift_density': 'clock',
    'jitter_ns': 'clock',
    'policy': 'stamps',
    'latency_ns': 'stamps',
    'random_latency_ns': 'stamps',
    'fit_time_constant_s': 'stamps',
    'resync_ns': 'stamps',
    'time_offset_ns': 'stamps',
    'drop_probability': 'delivery',
    'drop_run_mean': 'delivery',
    'duplicate_probability': 'delivery',
    'read_period_ns': 'delivery',
    'read_phase_ns': 'delivery',
    'burst_stamps_read_time': 'delivery',
}
#: What each field means, with its unit and range.
TIMING_MEANINGS: Dict[str, str] = {
    'offset_ns': "the true instant of the sensor's sample 0, ns, an integer in [-2**61, 2**61]",
    'frequency_error_ppm': "the sensor clock's frequency error, ppm, in [-10000, 10000]: "
                           'positive runs fast, its samples come early',
    'drift_density': "the random walk of the sensor clock's frequency, ppm/sqrt(s), in [0, 1]",
    'jitter_ns': 'the RMS of the white sampling jitter, ns, in [0, dt / 20]',
    'policy': "the driver's stamp: true (the true instant), sensor (the sensor's count n dt), "
              'arrival (the host arrival time) or fitted (the count mapped to host time by a '
              'filtered fit of the arrivals)',
    'latency_ns': 'the constant part of the arrival latency, ns, an integer in [0, 10**12] '
                  '(arrival, fitted)',
    'random_latency_ns': 'the mean of the exponential random part of the arrival latency, ns, '
                         'in [0, 1e11] (arrival, fitted)',
    'fit_time_constant_s': 'the time constant of the fitted mapping, s, in [dt, 10**6 dt] '
                           '(fitted)',
    'resync_ns': "ns of the sensor's count between re-syncs of the fitted mapping, an integer "
                 'in [0, 2**62]; 0: every sample (fitted)',
    'time_offset_ns': "the IMU's time offset against the rest of the robot, added to every "
                      'stamp, ns, an integer in [-2**60, 2**60]',
    'drop_probability': 'the stationary rate of dropped samples, in [0, 0.5]',
    'drop_run_mean': 'the mean run of consecutive drops, samples, in [1, 1e6]',
    'duplicate_probability': 'the probability that a kept sample is handed over twice, in '
                             '[0, 1]',
    'read_period_ns': "the driver's FIFO read period, ns, an integer in [0, 10**15]; 0: no "
                      'FIFO',
    'read_phase_ns': 'the true instant of FIFO read 0, ns, an integer in [0, read_period_ns - 1]',
    'burst_stamps_read_time': 'every message of a FIFO read stamped with the read time (a '
                              'common driver bug; needs a FIFO)',
}


def _mcu_uart(dt_ns: int) -> Dict[str, Any]:
    # A microcontroller's timer samples the IMU; 40-byte frames go over a UART at 115200 baud
    # (10 bits a byte: 3.47 ms a frame) and the driver fits the sensor's count to their
    # arrivals. Its first sample comes 10 us after the run's start: a jittered sample 0 (at
    # most 8.3 jitter_ns early) never falls before model time 0.
    return {'offset_ns': 10_000, 'frequency_error_ppm': 30.0,
            'jitter_ns': min(1_000.0, dt_ns / 20),
            'policy': 'fitted', 'latency_ns': 3_472_222, 'random_latency_ns': 500_000.0,
            'fit_time_constant_s': max(1.0, dt_ns / 1e9), 'drop_probability': 1e-4}


def _usb_fifo(dt_ns: int) -> Dict[str, Any]:
    # A MEMS IMU on its own oscillator, read over USB from its FIFO every 4 samples; the
    # driver stamps each sample from the sensor's count.
    return {'frequency_error_ppm': 500.0, 'policy': 'sensor', 'read_period_ns': 4 * dt_ns,
            'drop_probability': 1e-4, 'drop_run_mean': 4.0, 'duplicate_probability': 1e-5}


def _arrival_stamps(dt_ns: int) -> Dict[str, Any]:
    # A driver that stamps each sample when the host receives it.
    return {'frequency_error_ppm': 20.0, 'policy': 'arrival', 'latency_ns': 1_000_000,
            'random_latency_ns': min(200_000.0, dt_ns / 5)}


def _fifo_read_time_stamps(dt_ns: int) -> Dict[str, Any]:
    # The common FIFO bug: every sample of a read stamped with the read time.
    return {**_usb_fifo(dt_ns), 'burst_stamps_read_time': True}


#: The timing presets: name -> the values at a tick length, ns (docs/timing.md §9 gives their
#: sources, or marks them assumed). ``ideal``, every field at its default, changes nothing.
TIMING_PRESETS: Dict[str, Callable[[int], Dict[str, Any]]] = {
    'ideal': lambda dt_ns: {},
    'mcu_uart': _mcu_uart,
    'usb_fifo': _usb_fifo,
    'arrival_stamps': _arrival_stamps,
    'fifo_read_time_stamps': _fifo_read_time_stamps,
}

# quat_ref montecarlo examples/timing_campaign.yaml
# Two estimators on 10 Hz coning with a tactical gyro, under five sensor timings, 10 seeds
# each, 10 s at 1 kHz: rotvec2 integrates each message's rate over its stamp interval, arw
# (examples/montecarlo_estimator.py) sums the sensor's increments and ignores the stamps.
motions:
  - params_file: ../config/coning.yaml      # relative to this file
errors:
  - tactical
timings:
  - ideal                                    # each sample on its tick, stamped exactly
  - name: skew_sensor                        # stamped n dt by a clock 200 ppm fast
    frequency_error_ppm: 200.0
    policy: sensor
  - name: skew_true                          # the same clock, stamped at the true instants
    frequency_error_ppm: 200.0
    policy: 'true'
  - name: drops                              # 1 % of the samples lost, one at a time
    drop_probability: 0.01
  - fifo_read_time_stamps                    # a FIFO read every 4 samples, all stamped then
seeds: {first: 0, count: 10}
durations: [10.0]
estimators:
  - rotvec2
  - name: arw
    entry_point: montecarlo_estimator:make_estimator
    path: .

# quat_ref montecarlo examples/front_end_campaign.yaml
# rotvec2 on 10 Hz coning with a tactical gyro, 10 seeds of 10 s at 1 kHz, four grades: the
# gyro's true means, the same behind a first-order front end of 200 Hz and of 30 Hz (the
# filter's gain and delay cost the estimate), and the same warming up after power-on.
motions:
  - params_file: ../config/coning.yaml      # relative to this file
errors:
  - tactical
  - name: tactical_200hz
    error_model: tactical
    front_end:                               # the fields of the front_end.gyro.* rows
      gyro: {output: integrating, analog: first_order, bandwidth_hz: 200.0}
  - name: tactical_30hz
    error_model: tactical
    front_end:
      gyro: {output: integrating, analog: first_order, bandwidth_hz: 30.0}
  - name: tactical_warm_up
    error_model: tactical
    temperature: {preset: mems_warm_up, tau: 5.0}   # the temperature.* fields; 5 s time constant
seeds: {first: 0, count: 10}
durations: [10.0]
estimators:
  - rotvec2

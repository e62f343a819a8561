# The leaderboard of docs/leaderboard.md: the library filters users trust (docs/estimators.md)
# and the package's own strapdown integrators, on the paper's four cases, coning and the
# navigation motion, under the four error grades, 8 seeds of 20 s each (1728 runs). Reproduce
# docs/leaderboard.md, .html and .png byte for byte (their first lines give the commands):
#   quat_ref montecarlo examples/leaderboard.yaml --out leaderboard_results
#   quat_ref leaderboard examples/leaderboard.yaml --results leaderboard_results ...
# The library filters correct their tilt with gravity and refuse a motion without it: the
# paper's cases and coning are given g here (the rotation is theirs, the IMU at rest in
# position, so the accelerometer reads gravity turned into the body); coning runs at 200 Hz,
# a common IMU rate, which keeps the campaign at a few minutes on two workers.
motions:
  - {params_file: ../config/paper_fig1_2.yaml, gravity: 9.80665}
  - {params_file: ../config/paper_fig3_4.yaml, gravity: 9.80665}
  - {params_file: ../config/paper_fig5_6.yaml, gravity: 9.80665}
  - {params_file: ../config/paper_fig7_8.yaml, gravity: 9.80665}
  - {name: coning_200hz, params_file: ../config/coning.yaml, gravity: 9.80665, dt: 0.005}
  - params_file: ../config/navigation.yaml
errors: [none, consumer, tactical, navigation]
seeds: {first: 0, count: 8}
durations: [20.0]
estimators: [rotvec1, rotvec2, rotvec5, vqf, fusion, madgwick, mahony, ekf, gtsam]

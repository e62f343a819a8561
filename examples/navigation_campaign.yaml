# quat_ref montecarlo examples/navigation_campaign.yaml --plot navigation.png
# The navigation-grade motion of config/navigation.yaml (Earth rate, a 20 m circle at 5 m/s,
# lever arm, mounting, magnetometer) under two error grades: the gyro integrator rotvec2
# against a complementary filter that also reads the accelerometer and the magnetometer
# (examples/navigation_estimator.py). 8 seeds each, 20 s at 100 Hz.
motions:
  - params_file: ../config/navigation.yaml   # relative to this file
errors:
  - consumer
  - tactical
seeds: {first: 0, count: 8}
durations: [20.0]
estimators:
  - rotvec2
  - name: complementary                      # examples/navigation_estimator.py
    entry_point: navigation_estimator:make_estimator
    path: .

# Regular precession (docs/model.md §5): spin at omega_s about the body x axis, which is
# tilted by theta and precesses at omega_p about the reference x axis, sampled at 100 Hz.
# The body starts tilted by theta about y (not at identity).
# Run: quat_ref bench --params config/precession.yaml
/**:
  ros__parameters:
    model: precession
    omega_p: 0.5                 # rad/s
    omega_s: 6.0                 # rad/s
    theta: 0.3                   # rad
    dt: 0.01                     # s: 100 Hz
    duration: 60.0               # s

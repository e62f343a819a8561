# Classic coning (docs/model.md §4): the body x axis sweeps a cone of half-angle alpha at
# Omega, as on a vibrating vehicle. 10 Hz coning of 0.57 deg sampled by a 1 kHz gyro.
# The body starts tilted by alpha about y (not at identity).
# Run: quat_ref bench --params config/coning.yaml
/**:
  ros__parameters:
    model: coning
    alpha: 0.01                  # rad, cone half-angle
    omega: 62.83185307179586     # rad/s (10 Hz)
    dt: 0.001                    # s: 1 kHz
    duration: 10.0               # s

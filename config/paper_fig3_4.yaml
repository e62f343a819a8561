# The source paper's case Fig. 3-4 (Plaksiy 2016, formulas 11, 3, 9: eta = 1, xi = 0):
# all six configuration-space trajectories differ.
# dt = 0.1 s and 2000 s, as in the paper.
/**:
  ros__parameters:
    model: three_frequency
    k1: 0.015
    k2: 0.025
    k3: 0.03
    eta: 1.0
    xi: 0.0
    dt: 0.1
    duration: 2000.0

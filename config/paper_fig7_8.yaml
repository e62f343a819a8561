# The source paper's case Fig. 7-8 (Plaksiy 2016, formulas 11, 3, 9: eta = 1, xi = 0):
# resonant: k2 = k3; lambda1 = lambda2.
# dt = 0.1 s and 2000 s, as in the paper.
/**:
  ros__parameters:
    model: three_frequency
    k1: 0.005
    k2: 0.025
    k3: 0.025
    eta: 1.0
    xi: 0.0
    dt: 0.1
    duration: 2000.0

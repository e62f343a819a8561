# The source paper's case Fig. 1-2 (Plaksiy 2016, formulas 11, 3, 9: eta = 1, xi = 0):
# quasi-coordinates periodic; lambda1(lambda0) and lambda2(lambda0) alike.
# dt = 0.1 s and 2000 s, as in the paper.
/**:
  ros__parameters:
    model: three_frequency
    k1: 0.015
    k2: 0.025
    k3: 0.005
    eta: 1.0
    xi: 0.0
    dt: 0.1
    duration: 2000.0

# Constraint region, valleys, GQS and the synthetic planner (fourpin.region / valleys /
# gqs / planner). SI units: metres, radians unless a key says _deg.
silhouette:
  gamma_step_deg: 1.0     # orientation step of the per-object envelope tables (360 / step even)
  du: 0.00025             # m, abscissa step of the envelope tables
region:                   # default grid of GraspScorer.region: strides on the tables
  gamma_stride: 1         # -> 1 deg
  x_stride: 2             # -> 0.5 mm
contact_tol: 0.0001       # m, a pin is on the contour when | d(centre) - pin_radius | <= this
closure_tol: 1.0e-6       # min null-vector weight (sum 1) / rank tolerance of the closure tests
gqs_cache_size: 256       # LRU entries of (p1, p2, r) regions per GraspScorer
q_star_tries: 8           # four-contact minima refined (ascending q) to find the global
                          # form-closure valley q* of a setting
gqs_round: 1.0e-6         # m, (p1, p2, r) rounding of the region cache key
planner:
  coarse_gamma_stride: 2  # -> 2 deg
  coarse_x_stride: 4      # -> 1 mm
  p_values: 6             # coarse samples of p1 and of p2 over their ranges
  r_values: 5             # coarse samples of r over its range
  fallback_p_values: 10   # the finer grid searched when the coarse one finds no grasp
  fallback_r_values: 9
  window: 3               # cells, the ring radius of the coarse depth lower bound
  candidates: 24          # coarse minima refined exactly and tested for closure
  refine_rounds: 2        # (p1, p2, r) local refinement rounds around the best grasp
  min_depth: 0.0002       # m, a planned grasp's valley must be at least this deep
  aim_candidates: 4       # planner.aim: coarse candidates refined per given setting
  exact_tol: 1.0e-6       # m, a planned grasp's pins touch to within this
  # m: a valley must survive pins this much thinner (the physics' contacts and the
  # camera's contour are not exact to a tenth of a millimetre); 0 skips the test
  robust_margin: 0.0002
  robust_shift: [0.001, 2.0]   # m, deg: how far the thin pins' valley may lie from it

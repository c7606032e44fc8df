# Where does the pentagram stop being feasible? Path scale (× the 0.182 m circumradius) × duration T.
# Run:  ndso sweep examples/sweeps/pentagram_feasibility.yaml
sweep: pentagram-feasibility
base: "4.1-set4"
description: "feasibility and drift of full NDSO over path scale and duration"
grid:
  path_scale: [0.5, 0.75, 1.0, 1.1, 1.25, 1.5, 2.0]
  duration: [2.0, 3.0, 4.0, 5.0, 6.0, 8.0]

# §4.5 as a Monte Carlo study: the perturbed LVI-PDNN (62)/(64) over 1,000 random draws.
# Run:  ndso sweep examples/sweeps/robustness_4.5.yaml            (local Dask cluster)
#       ndso sweep examples/sweeps/robustness_4.5.yaml --scheduler tcp://host:8786
#       ndso sweep examples/sweeps/robustness_4.5.yaml --count 100   (the first 100 seeds; rerun for the rest)
# Not every draw tracks: summary.md counts the runs per outcome class and lists the worst seeds,
# each with its replay command (ndso run 4.5 --seed N).
sweep: robustness-4.5
base: "4.5"
description: "drift and error of the perturbed network over 1,000 seeds"
seeds: {start: 0, count: 1000}

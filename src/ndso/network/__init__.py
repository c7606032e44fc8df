"""The LVI-PDNN network (61)/(62) as compiled kernels.

Its field, the perturbation (64), and its integration together with the robot.
"""

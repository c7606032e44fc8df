"""Data shipped with ndso: robot tables, the paper's limits, initial states and tables."""

"""Experiment files: a safe YAML loader with line numbers, schema validation and the builder."""

from .build import Experiment, build_experiment, check_before_running, load_experiment, shipped_ids, shipped_path
from .loader import Located, load_yaml
from .schema import validate_experiment

__all__ = [
    "Experiment",
    "build_experiment",
    "check_before_running",
    "load_experiment",
    "shipped_ids",
    "shipped_path",
    "Located",
    "load_yaml",
    "validate_experiment",
]

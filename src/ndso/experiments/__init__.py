"""The paper's experiments as YAML files (``ndso experiments`` lists them)."""

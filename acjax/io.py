"""Reading the files acjax takes: YAML through the fastest safe loader, and its errors in
one line."""

from acjax._yaml import safe_load, yaml_problem

__all__ = ["safe_load", "yaml_problem"]

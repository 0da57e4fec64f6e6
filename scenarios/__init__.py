"""Scenario ladders shipped as package data, one YAML file per plant (see acjax.load_ladder)."""

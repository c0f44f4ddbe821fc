"""Experiment configs: :mod:`frankctl.config.schema` (what a config may say) and
:mod:`frankctl.config.load` (reading one: files, ``--set`` overrides, messages)."""

"""Run directories and what writes them (docs/run-format.md), one job a module:

- :mod:`frankctl.runs.rundir`: claiming ``--out`` or a fresh directory, :class:`~frankctl.runs.rundir.RunWriter`
  (config, overrides, metadata, status, the streams), JSON that stays valid;
- :mod:`frankctl.runs.writers`: files created new and never through a link, the CSV writers
  (rows flushed as they are written, so an interrupted run keeps every row up to then);
- :mod:`frankctl.runs.signals`: SIGTERM as Ctrl-C, interrupts held back for bookkeeping;
- :mod:`frankctl.runs.provenance`: the git state and library versions metadata.json records.

Here: the run statuses every room that reads or writes a run shares.
"""
from __future__ import annotations

# A run that did every hop: "completed_with_clamps" when some commands were out of the robot's
# reach and the planner aimed at the nearest reachable hop instead (steps.csv "clamped").
# "completed_degraded": a hardware run that did every hop on a link too late too often for the
# hops to count as the controller's (frankctl/experiments/hardware.py degraded_reason).
COMPLETED_STATUSES = frozenset({"completed", "completed_with_clamps", "completed_degraded"})
# Statuses after which the run wrote everything it was going to write. "fell" is a legitimate
# end of an experiment (the robot lost balance), not a broken run.
FINAL_STATUSES = COMPLETED_STATUSES | {"fell"}

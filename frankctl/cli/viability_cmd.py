"""`frankctl viability CONFIG`: the viable set of the hop map, its files and its Q-map figure."""
from __future__ import annotations

from pathlib import Path
from typing import List

import typer

from frankctl.cli.common import out_path, user_errors


def viability_command(
    config: Path = typer.Argument(..., help="a viability config (configs/viability.yaml)"),
    out: Path = typer.Option(..., "--out", parser=out_path, help="output folder (created)"),
    set_: List[str] = typer.Option([], "--set", help="override a key: viability.steps=[0,0.03]"),
    figure: bool = typer.Option(True, "--figure/--no-figure", help="draw viability.png"),
) -> None:
    """Viable apex states and actions of the hop map on a grid, flat and per ground step."""
    with user_errors():
        from frankctl.config.load import load_config
        from frankctl.experiments.viability import ViabilityConfig, compute, summary, write

        loaded, _ = load_config(config, ViabilityConfig, set_)
        assert isinstance(loaded, ViabilityConfig)
        cfg = loaded
        res = compute(cfg)
        paths = write(res, cfg, out)
        if figure:
            from frankctl.report.viability_figure import save, viability_figure

            paths.append(save(viability_figure(res, f"viability of the hop map ({cfg.viability.model})"),
                              out / "viability.png"))
    for row in summary(res):
        print(f"step {1e3 * row['step_m']:+.1f} mm: {row['viable_states']}/{row['states']} apex states viable, "
              f"{row['viable_pairs']}/{row['pairs']} state-action pairs ({row['non_failing_pairs']} do not fail at once)")
    for p in paths:
        print(f"wrote {p}")

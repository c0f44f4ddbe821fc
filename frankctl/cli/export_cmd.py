"""`frankctl export mjcf`: the robot as a MuJoCo model file (docs/mujoco.md)."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from frankctl.cli.common import error_line, user_errors, out_path

export_app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False)


@export_app.command("mjcf")
def mjcf_cmd(
    source: Path = typer.Argument(..., help="robot parameter file (configs/frank.yaml) or an experiment config, "
                                  "whose ground contact and plant.scale are then used", show_default=False),
    out: Optional[Path] = typer.Option(None, "--out", parser=out_path, help="file to write [default: <stem>.xml here]"),
    set_: list[str] = typer.Option([], "--set", metavar="KEY=VALUE",
                                   help="experiment config only: override a value (repeatable)"),
    force: bool = typer.Option(False, "--force", help="overwrite an existing file"),
) -> None:
    """Write the MJCF that `plant.engine: mujoco` simulates; `python -m mujoco.viewer --mjcf FILE` shows it."""
    from frankctl.config.load import load_experiment
    from frankctl.params import load_params
    from frankctl.sim.mjcf import ContactSpec, mjcf_xml
    from frankctl.userfiles import read_yaml_mapping

    with user_errors():
        data = read_yaml_mapping(source, what="robot parameter file or experiment config")
        if "kind" in data or "robot" in data:
            cfg, _ = load_experiment(source, set_, None)
            params = cfg.plant_params()
            contact = ContactSpec(cfg.ground.stiffness_N_per_m, cfg.ground.damping_Ns_per_m, params.ground_mu)
            timestep = cfg.plant.mujoco_timestep_s
        else:
            if set_:
                error_line(f"--set applies to experiment configs; {source} is a robot parameter file")
                raise typer.Exit(2)
            params = load_params(source)
            contact = ContactSpec(mu=params.ground_mu)
            timestep = 2e-4
        xml = mjcf_xml(params, contact, timestep)
    target = out if out is not None else Path(source.stem + ".xml")
    if target.exists() and not force:
        error_line(f"{target}: exists (use --force to overwrite)")
        raise typer.Exit(2)
    try:
        target.write_text(xml)
    except OSError as exc:
        error_line(f"{target}: cannot write: {exc.strerror}")
        raise typer.Exit(2)
    print(f"wrote {target} (MuJoCo model of FRANK; docs/mujoco.md)")

"""The frankctl command line: one typer app, one sub-app per command group."""
from typing import Optional

import typer

from frankctl.cli.compile_cmd import compile_command
from frankctl.cli.config_cmd import config_app
from frankctl.cli.export_cmd import export_app
from frankctl.cli.status_cmd import status_command
from frankctl.cli.hardware_cmd import emulate, run_hardware
from frankctl.cli.replicate_cmd import replicate_command
from frankctl.cli.report_cmd import report_command
from frankctl.cli.simulate_cmd import simulate
from frankctl.cli.sweep_cmd import sweep_command
from frankctl.cli.sysid_cmd import sysid_app
from frankctl.cli.viability_cmd import viability_command

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Simulate, run, identify and report 4th-order PFL control of the FRANK hopper.")
app.command("simulate")(simulate)
app.command("run-hardware")(run_hardware)
app.command("emulate")(emulate)
app.command("report")(report_command)
app.command("sweep")(sweep_command)
app.command("replicate")(replicate_command)
app.command("status")(status_command)
app.command("compile")(compile_command)
app.command("viability")(viability_command)
app.add_typer(sysid_app, name="sysid", help="Identify the robot's parameters from logged data.")
app.add_typer(export_app, name="export", help="Write the robot in another tool's format (export mjcf: MuJoCo).")
app.add_typer(config_app, name="config", help="Show a config as resolved (config show), list valid keys (config keys).")


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import PackageNotFoundError, version

        try:
            v = version("frankctl")
        except PackageNotFoundError:  # a source tree run without installing
            v = "unknown (not installed)"
        print(f"frankctl {v}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Optional[bool] = typer.Option(None, "--version", callback=_version, is_eager=True,
                                           help="print the version and exit"),
) -> None:
    """frankctl: FRANK hopper control tools."""

if __name__ == "__main__":  # pragma: no cover
    app()

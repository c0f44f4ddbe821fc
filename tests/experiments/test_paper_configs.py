"""configs/paper/*: the paper's method as printed, not frankctl's improvements."""
import pytest

from frankctl.layout import CG_FF, CG_VARIANT, ENERGY_PAPER_EQ7, CG_ENERGY_MODE, VARIANT_REDUCED_PRINTED
from frankctl.build import controller_array
from tests.conftest import CONFIGS, load

PAPER = ("fig2_vertical", "fig2_forward", "fig4_fig5", "fig7")


@pytest.mark.parametrize("name", PAPER)
def test_paper_configs_say_so_and_plan_in_flight_only(name):
    assert "the paper's method as printed" in (CONFIGS / "paper" / f"{name}.yaml").read_text().lower()
    cfg = load(f"paper/{name}.yaml")
    assert cfg.planner.replan_at_touchdown is False and cfg.controller.rate_hz == 1000


def test_fig5_paper_pfl_is_the_printed_reduced_pfl_without_feedforward():
    cfg = load("paper/fig4_fig5.yaml")
    assert cfg.controller.kind == "pfl" and cfg.controller.variant == "reduced_printed"
    assert cfg.controller.feedforward is False
    cg = controller_array(cfg)  # what the compiled controller is actually given
    assert int(cg[CG_VARIANT]) == VARIANT_REDUCED_PRINTED and cg[CG_FF] == 0.0


def test_fig7_paper_pfl_is_eq4_eq5_without_feedforward():
    """Sec. V implements "the 4-th order PFL (4)-(5)": the full construction, eq. 5 as printed."""
    cfg = load("paper/fig7.yaml")
    assert cfg.controller.kind == "pfl" and cfg.controller.variant == "full"
    assert controller_array(cfg)[CG_FF] == 0.0


def test_fig5_paper_config_uses_eq7_as_printed_at_the_papers_speed():
    cfg = load("paper/fig4_fig5.yaml")
    assert cfg.planner.energy == "paper_eq7" and int(controller_array(cfg)[CG_ENERGY_MODE]) == ENERGY_PAPER_EQ7
    assert cfg.touchdown.xdot_r == 0.42 and cfg.touchdown.theta0_deg == -3.0


def test_fig7_paper_config_uses_the_caption_values():
    cfg = load("paper/fig7.yaml")
    assert cfg.kind == "step_length" and cfg.touchdown.xdot_r == 0.4 and cfg.touchdown.theta0_deg == -3.0
    assert cfg.commands.hold_hops == 3


@pytest.mark.parametrize("name", ("apex_height", "apex_height_baseline", "apex_height_realistic", "step_length"))
def test_improved_configs_say_so(name):
    assert "frankctl's improved method" in (CONFIGS / f"{name}.yaml").read_text()

"""Every configs/paper/*.yaml header claim is what the config's settings do.

Each header is read as text; every phrase in CLAIMS that it contains obliges the loaded config
(through the same path as the CLI) to the settings beside it. A header that says "reduced PFL as
printed" over `controller.variant: reduced`, or "eq. 7 as printed" over a re-derived energy, fails
here. Every paper config must make at least the claims of REQUIRED, so a header cannot dodge the
test by saying nothing.
"""
from __future__ import annotations

import re

import pytest

from tests.conftest import CONFIGS, load

PAPER = sorted(p.stem for p in (CONFIGS / "paper").glob("*.yaml"))


def _header(name: str) -> str:
    """The comment lines before the first key, joined and with whitespace collapsed, lower case."""
    lines = []
    for line in (CONFIGS / "paper" / f"{name}.yaml").read_text().splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    return re.sub(r"\s+", " ", " ".join(lines)).lower()


# phrase in the header -> (what it claims, check on the loaded config)
CLAIMS = {
    "reduced pfl as printed": ("controller.variant: reduced_printed",
                               lambda c: c.controller.kind == "pfl" and c.controller.variant == "reduced_printed"),
    "eq. 7 as printed": ("planner.energy: paper_eq7", lambda c: c.planner.energy == "paper_eq7"),
    "no l''''_ref feed-forward": ("controller.feedforward: false", lambda c: c.controller.feedforward is False),
    "no re-planning at touch-down": ("planner.replan_at_touchdown: false",
                                     lambda c: c.planner.replan_at_touchdown is False),
    "the plan is made at take-off only": ("planner.replan_at_touchdown: false",
                                          lambda c: c.planner.replan_at_touchdown is False),
    "1 khz": ("controller.rate_hz: 1000", lambda c: c.controller.rate_hz == 1000),
    "no reference start blend": ("controller.t_blend_s: 0", lambda c: c.controller.t_blend_s == 0),
    "eq. 6 for the touch-down angle": ("touchdown.kind: raibert", lambda c: c.touchdown.kind == "raibert"),
    "theta0 = -3 deg": ("touchdown.theta0_deg: -3", lambda c: c.touchdown.theta0_deg == -3.0),
    "k = 0.3 rad per m/s": ("touchdown.K: 0.3", lambda c: c.touchdown.K == 0.3),
    "xdot_r = 0.4 m/s": ("touchdown.xdot_r: 0.4", lambda c: c.touchdown.xdot_r == 0.4),
    "at 0.42 m/s": ("touchdown.xdot_r: 0.42", lambda c: c.touchdown.xdot_r == 0.42),
    "the full construction of sec. iii": ("controller.variant: full", lambda c: c.controller.variant == "full"),
    "changes every 3 hops": ("commands.hold_hops: 3", lambda c: c.commands.hold_hops == 3),
    "simplistic pid": ("controller.baseline.law: pid", lambda c: c.controller.kind == "baseline"
                       and c.controller.baseline.law == "pid"),
    "no feed-forward from the command": ("a PID without the command feed-forward",
                                         lambda c: c.controller.kind == "baseline"
                                         and c.controller.baseline.law == "pid"),
    "vertical hopping: eq. 6 with theta0 = 0 and xdot_r = 0": (
        "touchdown.theta0_deg: 0, touchdown.xdot_r: 0, initial.xdot: 0",
        lambda c: c.touchdown.theta0_deg == 0 and c.touchdown.xdot_r == 0 and c.initial.xdot == 0),
    "no adaptation": ("adaptation.kind: none", lambda c: c.adaptation.kind == "none"),
    "contact-transient rules off": ("estimator.touchdown_rate: 0, estimator.takeoff_tol_m: 0.1, "
                                    "planner.replan_settled_s: 0 and, for PFL, controller.feedback_ramp_s: 0",
                                    lambda c: c.estimator.touchdown_rate == 0 and c.estimator.takeoff_tol_m >= 0.1
                                    and c.planner.replan_settled_s == 0
                                    and (c.controller.kind != "pfl" or c.controller.feedback_ramp_s == 0)),
}
REQUIRED = ("the paper's method as printed", "contact-transient rules off")


@pytest.mark.parametrize("name", PAPER)
def test_header_claims_are_the_settings(name):
    head, cfg = _header(name), load(f"paper/{name}.yaml")
    for phrase in REQUIRED:
        assert phrase in head, f"{name}: the header must say {phrase!r}"
    made = [phrase for phrase in CLAIMS if phrase in head]
    assert len(made) >= 3, f"{name}: a paper config's header states its settings ({made})"
    for phrase in made:
        what, check = CLAIMS[phrase]
        assert check(cfg), f"{name}: the header says {phrase!r}, which needs {what}"


@pytest.mark.parametrize("name", PAPER)
def test_paper_configs_use_no_frankctl_extension(name):
    """What "as printed" rules out, said or not: frankctl's options stay at the paper's values."""
    cfg = load(f"paper/{name}.yaml")
    assert cfg.adaptation.kind == "none"
    assert cfg.planner.replan_at_touchdown is False
    assert cfg.controller.rate_hz == 1000
    assert cfg.estimator.touchdown_rate == 0 and cfg.estimator.takeoff_tol_m >= 0.1  # docs/mujoco.md
    assert cfg.planner.replan_settled_s == 0
    if cfg.controller.kind == "pfl":
        assert cfg.controller.feedforward is False and cfg.controller.t_blend_s == 0
        assert cfg.controller.feedback_ramp_s == 0
        assert cfg.touchdown.kind == "raibert"
    if cfg.kind == "apex_height" and cfg.controller.kind == "pfl":
        assert cfg.planner.energy == "paper_eq7" and cfg.controller.variant == "reduced_printed"


def test_a_false_header_fails():
    """The check itself: the Fig. 5 header's "reduced PFL as printed" over frankctl's reduced PFL."""
    cfg = load("paper/fig4_fig5.yaml", "controller.variant=reduced")
    assert not CLAIMS["reduced pfl as printed"][1](cfg)
    assert not CLAIMS["eq. 7 as printed"][1](load("paper/fig4_fig5.yaml", "planner.energy=symmetry"))

"""The paper method's figures docs/paper.md states, and the replicate report's conclusions.

Figures: `frankctl simulate configs/paper/fig4_fig5.yaml [--set ...]`, pinned to the two decimals
docs/paper.md prints (the simulation is deterministic). Conclusions: replicate.what_differs
decides each sentence from the runs; fabricated runs with the opposite numbers must flip it.
"""
from __future__ import annotations

from types import SimpleNamespace

import pytest

from frankctl.experiments.replicate import what_differs
from frankctl.experiments.simulate import run_simulation
from tests.conftest import load


def _summary(*overrides: str) -> dict:
    return run_simulation(load("paper/fig4_fig5.yaml", *overrides), write=False, trace=False).summary


@pytest.fixture(scope="module")
def paper():
    return run_simulation(load("paper/fig4_fig5.yaml"), write=False, trace=False)


def test_apex_error_height_pct_is_of_the_commanded_height(paper):
    for s in paper.steps:
        assert s["apex_error_height_pct"] == pytest.approx(
            100 * abs(s["h_apex"] - s["h_cmd"]) / (s["h_cmd"] - s["ground_y"]), rel=1e-12)
        # the clearance reading is stricter by h/(h - L0)
        assert s["apex_error_pct"] == pytest.approx(
            s["apex_error_height_pct"] * (s["h_cmd"] - s["ground_y"]) / (s["h_cmd"] - 0.543 - s["ground_y"]))
    h = [s["apex_error_height_pct"] for s in paper.steps]
    assert paper.summary["apex_error_height_pct_mean"] == pytest.approx(sum(h) / len(h), rel=1e-12)
    assert paper.summary["apex_error_height_pct_mean_hop3on"] == pytest.approx(sum(h[3:]) / len(h[3:]), rel=1e-12)


# docs/paper.md, "The table" and "What differs and why" (make paper)
DOC_FIGURES = [
    ((), "apex_error_pct", 5.54, 0.64),
    ((), "apex_error_height_pct", 1.28, 0.05),
    (("controller.variant=reduced",), "apex_error_pct", 7.46, 0.56),
    (("controller.variant=reduced",), "apex_error_height_pct", 1.73, 0.05),
    (("robot.boom=false",), "apex_error_pct", 5.56, 0.54),
    (("planner.energy=paper_eq7_plus",), "apex_error_pct", 3.02, 0.56),
    (("planner.energy=symmetry",), "apex_error_pct", 0.90, 0.50),
]


@pytest.mark.parametrize("overrides, key, mean, std", DOC_FIGURES)
def test_paper_method_figures_docs_state(overrides, key, mean, std):
    s = _summary(*overrides)
    assert s["status"] == "completed"
    assert s[f"{key}_mean"] == pytest.approx(mean, abs=0.006)
    assert s[f"{key}_std"] == pytest.approx(std, abs=0.006)


def test_without_the_boom_the_two_reduced_pfls_are_one():
    """M_h = m_s and W_h = m_s*g without the boom: the printed and the boom-aware reduced PFL
    give the same run, so the boom's share is measured with the boom-aware one."""
    a = _summary("robot.boom=false")
    b = _summary("robot.boom=false", "controller.variant=reduced")
    # the same function, differently factored by sympy: equal to rounding
    assert a["apex_error_pct_mean"] == pytest.approx(b["apex_error_pct_mean"], rel=1e-9)


# --------------------------------------------------------------------------- what_differs

def _run(apex=1.0, step_mm=None, L_rms=0.5, steps=None):
    s = {"apex_error_pct_mean": apex, "L_rms_mm_mean": L_rms}
    if step_mm is not None:
        s["step_length_abs_error_mean"] = step_mm / 1e3
    return SimpleNamespace(summary=s, steps=steps or [])


def _runs(**change):
    below = [{"h_apex": 0.69, "h_cmd": 0.70}] * 4
    r = dict(paper_fig4_fig5=_run(5.5, L_rms=1.9, steps=below), improved_fig4_fig5=_run(0.02),
             paper_fig4_fig5_symmetry=_run(0.9), paper_fig4_fig5_no_boom=_run(5.56),
             paper_fig4_fig5_eq7_plus=_run(3.0), paper_fig4_fig5_reduced_boom=_run(7.46, L_rms=0.74),
             improved_fig4_fig5_delayed=_run(0.02), improved_fig4_fig5_flight_only=_run(0.03),
             improved_fig7=_run(step_mm=0.07), improved_fig7_flight_only=_run(step_mm=0.78),
             paper_fig7=_run(step_mm=0.51), paper_fig7_reduced=_run(step_mm=5.8),
             paper_fig2_vertical=_run(17.4), paper_fig2_forward=_run(17.35))
    for name, run in change.items():
        r[name] = run
    return "\n".join(what_differs(r))


def test_what_differs_says_what_the_runs_say():
    text = _runs()
    assert "most of the paper method's apex error" in text and "below the command on 4 of 4 hops" in text
    assert "the boom explains 1.90 of the 7.46 points" in text
    assert "3.00 %, lower than" in text
    assert "does little for Fig. 5" in text
    assert "the touch-down re-plan is most of the gain" in text
    assert "The reduced PFL as printed costs accuracy on Fig. 7" in text
    assert "does not degrade it further" in text and "does not reproduce" in text
    assert "(an order of magnitude or more)" in text


@pytest.mark.parametrize("change, gone, said", [
    (dict(paper_fig2_forward=_run(25.0)), "does not degrade it further", "degrades it further (25.00 %"),
    (dict(improved_fig4_fig5_flight_only=_run(0.3)), "does little for Fig. 5", "re-plan matters for Fig. 5"),
    (dict(improved_fig7_flight_only=_run(step_mm=0.08)), "most of the gain", "re-plan changes little"),
    (dict(paper_fig4_fig5_symmetry=_run(6.0)), "most of the paper method's", "not what limits the paper method"),
    (dict(paper_fig4_fig5_no_boom=_run(8.0)), "the boom explains", "The boom does not explain it"),
    (dict(paper_fig4_fig5_eq7_plus=_run(6.0)), "3.00 %, lower than", "6.00 %, not lower than"),
    (dict(paper_fig7_reduced=_run(step_mm=0.4)), "as printed costs accuracy", "as printed does not cost accuracy"),
    (dict(improved_fig4_fig5=_run(1.0)), "order of magnitude", "6× lower"),
])
def test_fabricated_runs_flip_the_sentence(change, gone, said):
    text = _runs(**change)
    assert gone not in text and said in text


@pytest.mark.parametrize("overrides, L_rms_mm", [((), 1.89), (("controller.variant=reduced",), 0.74)])
def test_printed_reduced_pfl_tracks_worse(overrides, L_rms_mm):
    """docs/model.md: the printed masses' stance |L - L_ref| RMS against the boom-aware one's."""
    assert _summary(*overrides)["L_rms_mm_mean"] == pytest.approx(L_rms_mm, abs=0.006)

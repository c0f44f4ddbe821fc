"""`frankctl replicate`: the paper's method as printed beside frankctl's improved method.

Runs every paper config (configs/paper/) and the improved config that matches it, each into its
own run directory under ``out``, and computes from them the table "paper reports -> frankctl,
paper method -> frankctl, improved method" for each number the paper states and the sentences
of "what differs". Only the paper's column is typed in here; every other cell is computed from
the runs just made. The page that shows them with the paper's figures is
frankctl.report.replicate's (the report sits above the experiments).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from frankctl.config.load import load_experiment
from frankctl.experiments.loop import NullSink, run_hops
from frankctl.build import make_sim_robot
from frankctl.experiments.simulate import RunResult, run_simulation
from frankctl.planning.step_length import GRID_SHAPE

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
VERTICAL = ["touchdown.theta0_deg=0", "touchdown.xdot_r=0", "initial.xdot=0"]


def _paper_commands() -> tuple[str, ...]:
    """The paper configs' apex commands (0.68-0.74 m, chosen for Fig. 3's 300-400 ms flights)
    and start height, as overrides: the improved PFL runs fly the same task as the paper's, so
    that an overlay or a table row compares the methods, not two command sequences (issue 26).
    Not the improved Fig. 2 baseline: its feed-forward is linearised at h0 = 0.63 m and tuned on
    0.60-0.66 m, and on these commands its apexes range over 0.68-0.96 m (43 % mean error;
    docs/paper.md): a re-tuning, not a replication. Its report group flies its own commands,
    with a PFL run on them (improved_fig2_pfl)."""
    paper = yaml.safe_load((CONFIGS / "paper" / "fig4_fig5.yaml").read_text(encoding="utf-8"))
    h = ", ".join(f"{v:g}" for v in paper["commands"]["h_apex"])
    return (f"commands.h_apex=[{h}]", f"initial.y_apex={paper['initial']['y_apex']:g}")


PAPER_COMMANDS = _paper_commands()
REPLAN_DELAY_TICKS = 10  # 10 ms at 1 kHz: several times the measured touch-down re-plan time


@dataclass(frozen=True)
class Spec:
    """One run: its directory name, config (relative to configs/) and overrides."""

    name: str
    config: str
    overrides: tuple[str, ...] = ()
    method: str = "paper"  # "paper" or "improved"
    note: str = ""


RUNS = (
    Spec("paper_fig2_vertical", "paper/fig2_vertical.yaml", note="PID on the apex error, vertical"),
    Spec("paper_fig2_forward", "paper/fig2_forward.yaml", note="PID on the apex error, forward"),
    Spec("paper_fig4_fig5", "paper/fig4_fig5.yaml",
         note="reduced PFL as printed (m_s, g), eq. 5, printed eq. 7, flight planning"),
    Spec("paper_fig7", "paper/fig7.yaml", note="PFL (4)-(5), SLIP planner at take-off only"),
    Spec("improved_fig2_vertical", "apex_height_baseline.yaml", tuple(VERTICAL), "improved",
         "PI + command feed-forward, vertical, on the 0.60-0.66 m commands it is tuned for"),
    Spec("improved_fig2_forward", "apex_height_baseline.yaml", (), "improved",
         "PI + command feed-forward, on the 0.60-0.66 m commands it is tuned for"),
    Spec("improved_fig2_pfl", "apex_height.yaml", (), "improved",
         "the improved PFL on the improved baseline's 0.60-0.66 m commands, for Fig. 2"),
    Spec("improved_fig4_fig5", "apex_height.yaml", PAPER_COMMANDS, "improved",
         "full PFL, feed-forward, model-exact energy, touch-down re-plan, the paper configs' commands"),
    Spec("improved_fig7", "step_length.yaml", (), "improved", "feed-forward, touch-down re-plan"),
    # What separates the two methods, one change at a time
    Spec("paper_fig4_fig5_symmetry", "paper/fig4_fig5.yaml", ("planner.energy=symmetry",), "paper",
         "as paper_fig4_fig5, frankctl's take-off derivation (planner.energy: symmetry: eq. 7's "
         "assumptions in the exact take-off kinematics, with the boom)"),
    # The printed take-off formula's error taken apart: the boom, the sign of its theta-dot term,
    # and the reduced PFL's masses
    Spec("paper_fig4_fig5_no_boom", "paper/fig4_fig5.yaml", ("robot.boom=false",), "paper",
         "as paper_fig4_fig5 on a robot without the boom (plant and model)"),
    Spec("paper_fig4_fig5_eq7_plus", "paper/fig4_fig5.yaml", ("planner.energy=paper_eq7_plus",), "paper",
         "as paper_fig4_fig5, the printed formula's theta-dot term with the other sign (frankctl's reading)"),
    Spec("paper_fig4_fig5_reduced_boom", "paper/fig4_fig5.yaml", ("controller.variant=reduced",), "paper",
         "as paper_fig4_fig5, the reduced PFL with the boom's M_h, W_h (frankctl's) instead of m_s, g"),
    Spec("improved_fig4_fig5_delayed", "apex_height.yaml",
         (*PAPER_COMMANDS, f"planner.replan_delay_ticks={REPLAN_DELAY_TICKS}"),
         "improved", f"as improved_fig4_fig5, the touch-down re-plan applied {REPLAN_DELAY_TICKS} ticks late"),
    Spec("improved_fig4_fig5_flight_only", "apex_height.yaml", (*PAPER_COMMANDS, "planner.replan_at_touchdown=false"),
         "improved", "as improved_fig4_fig5, planning in flight only (no touch-down re-plan)"),
    Spec("paper_fig7_reduced", "paper/fig7.yaml", ("controller.variant=reduced_printed",), "paper",
         "as paper_fig7 with the reduced PFL of Sec. IV as printed"),
    Spec("improved_fig7_flight_only", "step_length.yaml", ("planner.replan_at_touchdown=false",), "improved",
         "as improved_fig7, planning at take-off only (no touch-down re-plan)"),
)


@dataclass
class Row:
    """One line of the table: what the paper reports, and the two methods' numbers."""

    quantity: str
    paper: str
    paper_method: str
    improved: str
    source: str  # the runs the numbers come from


# --------------------------------------------------------------------------- numbers from runs

def _arr(res: RunResult, key: str) -> np.ndarray:
    return np.array([s.get(key, math.nan) for s in res.steps], dtype=float)


def stance_s(res: RunResult) -> np.ndarray:
    """Stance durations [s]: take-off minus touch-down of each hop."""
    return _arr(res, "t_to") - _arr(res, "t_td")


def flight_s(res: RunResult) -> np.ndarray:
    """Flight durations [s]: the next touch-down minus this take-off."""
    return _arr(res, "t_td")[1:] - _arr(res, "t_to")[:-1]


def _pm(a: float, b: float) -> str:
    fmt = ".3f" if abs(a) < 1 else ".2f"  # three decimals for the improved method's hundredths
    return "–" if a != a else f"{a:{fmt}} ± {b:{fmt}}"


def _range(a: np.ndarray, scale: float = 1e3, fmt: str = ".0f") -> str:
    a = a[np.isfinite(a)]
    return "–" if a.size == 0 else f"{a.min() * scale:{fmt}}–{a.max() * scale:{fmt}}"


def _apex(res: RunResult, height: bool = False) -> str:
    """Mean ± std apex error [%] of the commanded clearance, or (``height``) of the apex height."""
    s, key = res.summary, "apex_error_height_pct" if height else "apex_error_pct"
    return _pm(s[f"{key}_mean"], s[f"{key}_std"])


def _step_err(res: RunResult, counts: bool = True) -> str:
    s = res.summary
    text = f"{1e3 * s['step_length_abs_error_mean']:.3f} (max {1e3 * s['step_length_abs_error_max']:.3f})"
    return text + (f", {s['feasible_steps']} feasible / {s['infeasible_steps']} infeasible" if counts else "")


def table_rows(r: dict[str, RunResult]) -> list[Row]:
    """The table, every frankctl cell computed from the runs ``r`` (keyed by Spec.name)."""
    P, I = r["paper_fig4_fig5"], r["improved_fig4_fig5"]
    P7, I7 = r["paper_fig7"], r["improved_fig7"]

    def rate(res: RunResult) -> str:
        return f"{res.config.controller.rate_hz / 1e3:g}"

    def xd(res: RunResult) -> str:
        a = _arr(res, "xdot_apex")
        return f"{np.nanmean(a):.3f} ({np.nanmin(a):.3f}–{np.nanmax(a):.3f})"

    def plan_vs_flight(res: RunResult) -> str:
        # wall-clock times on this machine: median and worst hop
        fl, pl = flight_s(res), _arr(res, "plan_ms")
        text = (f"flight plan {np.nanmedian(pl):.2f} ms median, {np.nanmax(pl):.2f} max "
                f"(shortest flight {1e3 * np.nanmin(fl):.0f} ms)")
        if res.config.planner.replan_at_touchdown:
            re = _arr(res, "replan_ms")
            text += f"; touch-down re-plan {np.nanmedian(re):.2f} ms median, {np.nanmax(re):.2f} max"
        return text

    grid_points = GRID_SHAPE[0] * GRID_SHAPE[1]
    rows = [
        Row("Fig. 5 apex error, mean ± std [% of the commanded clearance, h_cmd − L0 − ground]",
            "1.6 ± 1.3 (hardware)", _apex(P), _apex(I), "fig4_fig5"),
        Row("Fig. 5 apex error, mean ± std [% of the commanded apex height, h_cmd − ground]",
            "1.6 ± 1.3 (hardware), if the caption means this", _apex(P, True), _apex(I, True), "fig4_fig5"),
        Row("Fig. 5 apex error, one change at a time [% of clearance]", "–",
            f"frankctl's take-off derivation (symmetry): {_apex(r['paper_fig4_fig5_symmetry'])}; "
            f"no boom: {_apex(r['paper_fig4_fig5_no_boom'])}; θ̇ term's other sign (paper_eq7_plus): "
            f"{_apex(r['paper_fig4_fig5_eq7_plus'])}; reduced PFL with M_h, W_h: "
            f"{_apex(r['paper_fig4_fig5_reduced_boom'])}",
            f"re-plan {REPLAN_DELAY_TICKS} ticks late: {_apex(r['improved_fig4_fig5_delayed'])}; "
            f"flight planning only: {_apex(r['improved_fig4_fig5_flight_only'])}",
            "paper_fig4_fig5_symmetry, paper_fig4_fig5_no_boom, paper_fig4_fig5_eq7_plus, "
            "paper_fig4_fig5_reduced_boom, improved_fig4_fig5_delayed, improved_fig4_fig5_flight_only"),
        Row("Stance duration, min–max [ms]", "as short as 150", _range(stance_s(P)), _range(stance_s(I)),
            "fig4_fig5"),
        Row("Controller rate [kHz]", "1", rate(P), rate(I), "fig4_fig5 config"),
        Row("Flight duration, min–max [ms]", "300–400 (Fig. 3)", _range(flight_s(P)), _range(flight_s(I)),
            "fig4_fig5"),
        Row("Planning done within the preceding flight", "required (Fig. 3)", plan_vs_flight(P),
            plan_vs_flight(I), "fig4_fig5"),
        Row("Forward speed at apex, mean (range) [m/s]", "commanded 0.42; noisy", xd(P), xd(I), "fig4_fig5"),
        Row("Step-length grid: points, median time [ms]", "≈500 in ≈250 (2nd-gen i7)",
            f"{grid_points}, {P7.summary['grid_ms_p50']:.1f}", f"{grid_points}, {I7.summary['grid_ms_p50']:.1f}",
            "fig7"),
        Row("Fig. 7 step-length error |S − S_ref|, mean (max) [mm]", "\"good accuracy for feasible step commands\"",
            _step_err(P7), _step_err(I7), "fig7"),
        Row("Fig. 7 step-length error, one change at a time [mm]", "–",
            f"reduced PFL as printed: {_step_err(r['paper_fig7_reduced'], False)}",
            f"take-off planning only: {_step_err(r['improved_fig7_flight_only'], False)}",
            "paper_fig7_reduced, improved_fig7_flight_only"),
        # the improved baseline on its own commands (PAPER_COMMANDS says why), against PFL on them
        Row("Fig. 2 baseline apex error, vertical [%] (improved: on its 0.60–0.66 m commands)",
            "\"very sub-par\"", _apex(r["paper_fig2_vertical"]), _apex(r["improved_fig2_vertical"]),
            "fig2_vertical"),
        Row("Fig. 2 baseline apex error, forward [%] (improved: on its 0.60–0.66 m commands)",
            "\"degrades further\" than vertical", _apex(r["paper_fig2_forward"]),
            _apex(r["improved_fig2_forward"]), "fig2_forward"),
        Row("Fig. 2 baseline / PFL apex error (forward), each pair on one set of commands",
            "PFL \"a considerable improvement\"", _ratio(r["paper_fig2_forward"], P),
            _ratio(r["improved_fig2_forward"], r["improved_fig2_pfl"]),
            "fig2_forward, fig4_fig5, improved_fig2_pfl"),
    ]
    return rows


def _ratio(base: RunResult, pfl: RunResult) -> str:
    a, b = base.summary["apex_error_pct_mean"], pfl.summary["apex_error_pct_mean"]
    return "–" if not (a == a and b == b and b > 0) else f"{a / b:.1f}×"


# --------------------------------------------------------------------------- what differs

# What the sentences below call "little" or "most": a factor of two either way
LITTLE = 2.0
DEGRADES_REL = 0.05  # forward hopping "degrades" the PID if its mean error is 5 % (relative) higher


def what_differs(r: dict) -> list[str]:
    """'What differs and why', each sentence decided by the runs ``r`` (Spec.name -> an object
    with ``summary`` and ``steps``, a RunResult): the same numbers can never carry the opposite
    conclusion. Plain text; render_page and write_tables format it."""
    def m(name: str, key: str = "apex_error_pct_mean") -> float:
        return float(r[name].summary[key])

    def step(name: str) -> float:
        return 1e3 * m(name, "step_length_abs_error_mean")

    P, I = m("paper_fig4_fig5"), m("improved_fig4_fig5")
    S, NB = m("paper_fig4_fig5_symmetry"), m("paper_fig4_fig5_no_boom")
    PL, RB = m("paper_fig4_fig5_eq7_plus"), m("paper_fig4_fig5_reduced_boom")
    steps = r["paper_fig4_fig5"].steps
    short = sum(1 for st in steps if st["h_apex"] < st["h_cmd"])
    out = []
    part = "most" if P - S > 0.5 * P else ("part" if S < P else "none")
    if part == "none":
        out.append(f"The printed take-off formula is not what limits the paper method: frankctl's take-off "
                   f"derivation (planner.energy: symmetry) gives {S:.2f} % against the printed formula's {P:.2f} %.")
    else:
        out.append(f"The printed take-off formula is {part} of the paper method's apex error: the paper method "
                   f"gives {P:.2f} % of the commanded clearance, its apex below the command on {short} of "
                   f"{len(steps)} hops, and with frankctl's take-off derivation instead (planner.energy: "
                   f"symmetry: eq. 7's assumptions put into the exact take-off kinematics, with the boom) "
                   f"{S:.2f} %.")
    # Without the boom M_h = m_s and W_h = m_s*g, so the two reduced PFLs coincide there: the
    # boom's share of the take-off formula's error is measured with the PFL that knows the boom.
    if NB < RB:
        out.append(f"With a reduced PFL that knows the boom (M_h, W_h) the printed formula misses by {RB:.2f} %; "
                   f"on a robot without the boom (robot.boom=false, where m_s and g are exact) by {NB:.2f} %: "
                   f"the boom explains {RB - NB:.2f} of the {RB:.2f} points, the rest is the θ-dependent take-off "
                   f"terms the formula leaves out (−L0·θ̇·sin θ_TO, the cos θ_TO factors).")
    else:
        out.append(f"The boom does not explain it: with a reduced PFL that knows the boom the printed formula "
                   f"misses by {RB:.2f} %, without the boom (robot.boom=false) by {NB:.2f} %.")
    out.append(f"The printed sign of the formula's θ̇ term lowers L̇_TO for θ̇_TD > 0, where the text says the "
               f"offset commands \"a slightly higher\" L̇_TO; with the other sign (planner.energy: "
               f"paper_eq7_plus) the error is {PL:.2f} %, {'lower' if PL < P else 'not lower'} than the "
               f"printed sign's {P:.2f} %.")
    Lp, Lb = m("paper_fig4_fig5", "L_rms_mm_mean"), m("paper_fig4_fig5_reduced_boom", "L_rms_mm_mean")
    out.append(f"The reduced PFL as printed (m_s, g on the boom robot) gives {P:.2f} % against {RB:.2f} % with "
               f"M_h, W_h, and a stance |L − L_ref| RMS of {Lp:.2f} mm against {Lb:.2f} mm: the printed masses "
               f"{'track worse' if Lp > Lb else 'track no worse'}"
               f"{', and their tracking error happens to offset part of the take-off formula' if P < RB else ''}.")
    ratio = P / I if I > 0 else math.inf
    out.append(f"The improved method gives {I:.3f} %, {ratio:.0f}× lower"
               f"{' (an order of magnitude or more)' if ratio >= 10 else ''}: it predicts θ_TO and θ̇_TO "
               f"instead of assuming symmetry, integrates the flight to the apex, and uses the full PFL with "
               f"the L⁗_ref feed-forward.")
    D, F = m("improved_fig4_fig5_delayed"), m("improved_fig4_fig5_flight_only")
    if max(D, F) < LITTLE * I:
        out.append(f"On this flat, noise-free simulation the touch-down re-plan does little for Fig. 5: applied "
                   f"{REPLAN_DELAY_TICKS} ticks late {D:.3f} %, left out {F:.3f} %, against {I:.3f} %.")
    else:
        out.append(f"The touch-down re-plan matters for Fig. 5: applied {REPLAN_DELAY_TICKS} ticks late "
                   f"{D:.3f} %, left out {F:.3f} %, against {I:.3f} %.")
    I7, F7 = step("improved_fig7"), step("improved_fig7_flight_only")
    P7, R7 = step("paper_fig7"), step("paper_fig7_reduced")
    if I7 * LITTLE < F7:
        out.append(f"For Fig. 7 the touch-down re-plan is most of the gain: take-off planning only gives "
                   f"{F7:.3f} mm mean |S − S_ref| against {I7:.3f} mm; the paper method gives {P7:.3f} mm.")
    else:
        out.append(f"For Fig. 7 the touch-down re-plan changes little: take-off planning only gives "
                   f"{F7:.3f} mm mean |S − S_ref| against {I7:.3f} mm; the paper method gives {P7:.3f} mm.")
    out.append(f"The reduced PFL as printed {'costs' if R7 > P7 else 'does not cost'} accuracy on Fig. 7: "
               f"{R7:.3f} mm against the full construction's {P7:.3f} mm.")
    V, Fw = m("paper_fig2_vertical"), m("paper_fig2_forward")
    pid_ratio = Fw / P if P > 0 else math.inf
    out.append(f"The paper's PID cannot anticipate command changes (its error is known only after the hop): "
               f"on step-to-step commands it gives {Fw:.2f} % in forward hopping, "
               f"{pid_ratio:.1f}× the paper method's PFL{'' if pid_ratio > 1 else ' (no worse than PFL)'}.")
    if Fw > V * (1 + DEGRADES_REL):
        out.append(f"Forward hopping degrades it further ({Fw:.2f} % against {V:.2f} % vertical), as the paper says.")
    else:
        out.append(f"Forward hopping does not degrade it further ({Fw:.2f} % against {V:.2f} % vertical, within "
                   f"{100 * DEGRADES_REL:.0f} %): the paper's claim of further degradation does not reproduce in "
                   f"this simulation.")
    out.append("Hardware effects (noise, model error, body flex, uneven floor) are not in these runs: the "
               "paper's 1.6 ± 1.3 % is a hardware figure, the others are simulation.")
    return out


def run_all(out: Path, hops: int | None = None, log: Callable[[str], None] = print
            ) -> tuple[dict[str, RunResult], list[str]]:
    """Every run of RUNS into its own directory under ``out`` (which must not exist or be empty);
    returns the results by Spec.name and the overrides added to every run (``hops``)."""
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise FileExistsError(f"{out} exists and is not empty; runs are never overwritten")
    extra = [f"commands.hops={hops}"] if hops else []
    # load every config first: a bad one fails before any run is made
    cfgs = {s.name: load_experiment(CONFIGS / s.config, list(s.overrides) + extra)[0] for s in RUNS}
    log("compiling (or loading the compiled code of) every controller and planner used ...")
    for cfg in cfgs.values():  # so that no run's plan times include compilation
        short = cfg.model_copy(update={"commands": cfg.commands.model_copy(update={"hops": 1})})
        run_hops(short, make_sim_robot(short), NullSink())
    runs: dict[str, RunResult] = {}
    for i, s in enumerate(RUNS, 1):
        cfg = cfgs[s.name]
        log(f"[{i}/{len(RUNS)}] {s.name}: configs/{s.config} {' '.join(s.overrides)} ({cfg.n_hops} hops)")
        argv = ["frankctl", "simulate", str(CONFIGS / s.config)]
        for o in list(s.overrides) + extra:
            argv += ["--set", o]
        argv += ["--out", str(out / s.name)]
        runs[s.name] = res = run_simulation(cfg, out=out / s.name, overrides=list(s.overrides) + extra,
                                            stem=s.name, argv=argv)
        sm = res.summary
        what = (f"step error {1e3 * sm['step_length_abs_error_mean']:.2f} mm" if cfg.kind == "step_length"
                else f"apex error {sm['apex_error_pct_mean']:.2f} %")
        log(f"      {sm['status']}, {sm['hops']} hops, {what}")
    return runs, extra

"""robot.boom_model: geometric, the boom as a rod of L_B pivoting at y_pivot (docs/model.md).

Physics, not code: without friction and motors the geometric flight and stance keep their energy;
the impacts can only lose energy; at the pivot's height (psi = 0) and for a long boom the sphere
is the plane, so the geometric model must become the effective one. Figures measured by these
tests themselves (the printed numbers in each docstring); bounds about 3x.
"""
import math

import numpy as np
import pytest

from frankctl.model import _equations as eq
from frankctl.model.hybrid import (FLIGHT, STANCE, flight_energy, stance_energy, stance_hip, takeoff_map,
                                   touchdown_map)
from frankctl.model.integrate import rk4_step
from frankctl.params import RobotParams

FRICTIONLESS = dict(b1=0.0, f1=0.0, b2=0.0, f2=0.0, b3=0.0)


def _p(**kw):
    return RobotParams(boom_model="geometric", **kw).to_array()


def _flight_drift(p, Xf, h=1e-4, n=3000):
    E0 = flight_energy(Xf, p)
    E = [E0]
    X = Xf.copy()
    for _ in range(n):
        X = rk4_step(FLIGHT, X, 0.0, 0.0, h, p)
        E.append(flight_energy(X, p))
    return max(abs(e - E0) for e in E), X


def test_geometric_flight_keeps_its_energy_without_friction():
    """Measured: 0.3 s of flight from y = 0.62 m, leg swinging, SEA ringing: |dE| 1.0e-13 J (round-off
    on about 160 J; a wrong term in the field or the energy shows at the mJ level)."""
    p = _p(**FRICTIONLESS)
    Xf = np.array([0.0, 0.62, 0.2, 0.03, 0.42, 1.5, -1.0, 0.1])
    drift, X = _flight_drift(p, Xf)
    assert drift < 3e-13
    assert X[1] > 0.6 and abs(X[2] - 0.2) > 0.1  # it did move: up, and the leg swung


def test_geometric_stance_keeps_its_energy_without_friction():
    """Measured: 0.15 s of stance through the compression bottom: |dE| 5.0e-14 J."""
    p = _p(**FRICTIONLESS)
    Xs = np.array([-0.2, 0.543, 0.02, 0.9, -1.2, 0.0])
    E0 = stance_energy(Xs, 0.0, p)
    X, drift = Xs.copy(), 0.0
    for _ in range(1500):
        X = rk4_step(STANCE, X, 0.0, 0.0, 1e-4, p)
        drift = max(drift, abs(stance_energy(X, 0.0, p) - E0))
    assert X[1] < 0.5  # the spring compressed
    assert drift < 1.5e-13


def test_geometric_impacts_lose_energy_and_keep_the_foot_still():
    """The touch-down and take-off maps are projections in the sphere's metric: energy only lost,
    the foot at rest after the strike, the leg on its stop after the take-off."""
    p = _p()
    rng = np.random.default_rng(5)
    for _ in range(20):
        th = rng.uniform(-0.3, 0.3)
        Xf = np.array([0.1, 0.543 * math.cos(th), th, 0.02, rng.uniform(-1, 1), rng.uniform(-2, -0.5),
                       rng.uniform(-2, 2), 0.0])
        Xs = np.empty(6)
        foot_x = touchdown_map(Xf, p, Xs)
        # foot still: the hip's stance velocity from (theta, L) is the flight's minus what stopped
        Ef, Es = flight_energy(Xf, p), stance_energy(Xs, 0.0, p)
        assert Es <= Ef + 1e-12
        x, y, _, _ = stance_hip(Xs, foot_x, 0.0, p)
        assert x == pytest.approx(Xf[0], abs=1e-12) and y == pytest.approx(Xf[1], abs=1e-12)
        Xs_to = np.array([th, 0.543, 0.02, rng.uniform(-2, 2), rng.uniform(0.5, 2.0), 0.0])
        Xf_to = np.empty(8)
        takeoff_map(Xs_to, foot_x, 0.0, p, Xf_to)
        assert flight_energy(Xf_to, p) <= stance_energy(Xs_to, 0.0, p) + 1e-12
        xs, ys, _, _ = stance_hip(Xs_to, foot_x, 0.0, p)
        assert (Xf_to[0], Xf_to[1]) == pytest.approx((xs, ys), abs=1e-12)


def _eff_geo(pe, pg, phase, X):
    if phase == STANCE:
        return (np.array(eq.stance_accel_effective(*X, 3.0, 1.0, pe)),
                np.array(eq.stance_accel_geometric(*X, 3.0, 1.0, pg)))
    return (np.array(eq.flight_accel_effective(*X, 3.0, 1.0, pe)),
            np.array(eq.flight_accel_geometric(*X, 3.0, 1.0, pg)))


def test_geometric_is_the_effective_model_at_the_pivot_height():
    """psi = 0 with the hip moving level (yd = 0): cos^2 psi is stationary there, so the sphere's
    metric and its first derivatives are the plane's and every field equals the effective one to
    round-off (with yd != 0 the sphere's curvature 1/L_B enters through yd^2: not the plane). The
    touch-down map only sees the metric, so it agrees at any speed."""
    pe = RobotParams(y_pivot=0.55).to_array()
    pg = RobotParams(y_pivot=0.55, boom_model="geometric").to_array()
    Xf = np.array([0.3, 0.55, 0.2, 0.03, 0.42, 0.0, 0.7, 0.1])
    a_e, a_g = _eff_geo(pe, pg, FLIGHT, Xf)
    assert a_g == pytest.approx(a_e, rel=1e-10, abs=1e-10)
    th, thd = 0.2, 0.7
    L = 0.55 / math.cos(th)
    Xs = np.array([th, L, 0.03, thd, L * thd * math.tan(th), 0.1])  # yd = Ld cos th - L thd sin th = 0
    a_e, a_g = _eff_geo(pe, pg, STANCE, Xs)
    assert a_g == pytest.approx(a_e, rel=1e-10, abs=1e-10)
    Xtd = np.array([0.3, 0.55, th, 0.03, 0.42, -1.1, 0.7, 0.1])
    Xs_e, Xs_g = np.empty(6), np.empty(6)
    assert touchdown_map(Xtd, pg, Xs_g) == pytest.approx(touchdown_map(Xtd, pe, Xs_e), abs=1e-12)
    assert Xs_g == pytest.approx(Xs_e, abs=1e-12)


def test_geometric_tends_to_the_effective_model_for_a_long_boom():
    """The difference is of order ((y - y_pivot)/L_B)^2. Measured at y - y_pivot = 0.12 m: the
    largest flight-acceleration gap 0.032 m/s^2 with FRANK's 2.12 m boom, 3.6e-4 at 20 m, 3.6e-6 at 200 m
    (the boom's mass kept, so only the geometry changes); bounds 3x."""
    gaps = {}
    for L_B in (2.12, 20.0, 200.0):
        pe = RobotParams(L_B=L_B, y_pivot=0.5).to_array()
        pg = RobotParams(L_B=L_B, y_pivot=0.5, boom_model="geometric").to_array()
        Xf = np.array([0.0, 0.62, 0.2, 0.03, 0.42, -1.5, 0.7, 0.1])
        a_e, a_g = _eff_geo(pe, pg, FLIGHT, Xf)
        gaps[L_B] = float(np.max(np.abs(a_g - a_e)))
    assert 0.0 < gaps[200.0] < gaps[20.0] < gaps[2.12]
    assert gaps[2.12] < 0.1
    assert gaps[200.0] < 1.1e-5
    # quadratic in 1/L_B: a tenfold longer boom, about a hundredfold smaller gap
    assert 30.0 < gaps[20.0] / gaps[200.0] < 300.0


def test_geometric_plant_costs_the_effective_planners_step_precision():
    """docs/mujoco.md's boom table on frankctl's own plant: the geometric plant under PFL and stance
    planners that keep M_h, W_h. Measured (step_length.yaml, 10 hops): mean |S - S_ref| 0.20 mm
    geometric (0.41 mm before the step-length planner's flight was integrated on the sphere),
    0.07 mm effective. Bounds: 3x, 0.6 mm, and geometric above twice the effective (measured 2.8x).
    Pinned to the fit on the target alone: with step_length.yaml's adaptation.touchdown_speed the
    learnt third term takes the geometric plant's cost out too (0.084 against 0.085 mm over these
    10 hops; 0.06 against 0.05 mm over 33, docs/mujoco.md's boom table), which says nothing of
    the models."""
    from pathlib import Path

    from frankctl.config.load import load_experiment
    from frankctl.experiments.simulate import run_simulation

    cfg_path = Path(__file__).resolve().parents[2] / "configs" / "step_length.yaml"
    err = {}
    for model in ("effective", "geometric"):
        cfg, _ = load_experiment(cfg_path, ["commands.hops=10", f"robot.boom_model={model}",
                                            "adaptation.touchdown_speed=false"])
        res = run_simulation(cfg, write=False, keep_trace=False)
        assert res.summary["status"] == "completed"
        err[model] = float(np.nanmean(np.abs([s["step_length_error"] for s in res.steps])))
    assert err["geometric"] < 0.6e-3
    assert err["geometric"] > 2.0 * err["effective"]


def test_closed_form_flight_misses_the_sphere_by_a_millimetre():
    """Why the step-length planner integrates the flight under robot.boom_model: geometric
    (reachable._flight_geometric): from one take-off (theta 0.069 rad, 0.40 m/s forward, 1.90 m/s
    up), the ballistic closed form and the integrated effective flight agree to 6.7e-8 m, while the
    geometric flight lands the foot 1.364 mm further (measured). Bounds: 0.2 um, and 3x either way."""
    from frankctl.build import controller_array
    from frankctl.config.load import load_experiment
    from frankctl.layout import CG_LA_FLIGHT
    from frankctl.model.hybrid import foot_offset_x
    from frankctl.planning.flight import STOP_TOUCHDOWN, predict_flight
    from frankctl.planning.reachable import flight_backsolve
    from pathlib import Path

    cfg_path = Path(__file__).resolve().parents[2] / "configs" / "step_length.yaml"
    th = 0.069
    Xf = np.array([0.0, 0.543 * math.cos(th), th, 0.02, 0.40, 1.90, -0.8, 0.0])
    miss = {}
    for model in ("effective", "geometric"):
        cfg, _ = load_experiment(cfg_path, [f"robot.boom_model={model}"])
        cg, p = controller_array(cfg), cfg.robot.to_array()
        x_closed = flight_backsolve(Xf, 0.0, -0.058, cg, p)[0]
        Xtd, _, ok = predict_flight(Xf, -0.058, cg[CG_LA_FLIGHT], 0.0, STOP_TOUCHDOWN, 2.5e-4, 3.0, cg, p)
        assert ok
        miss[model] = Xtd[0] - foot_offset_x(Xtd[2], cfg.robot.L0, Xtd[1], p) - x_closed
    assert abs(miss["effective"]) < 2e-7
    assert 1.364e-3 / 3 < miss["geometric"] < 3 * 1.364e-3


def test_geometric_flight_lands_on_the_planned_foothold_height():
    """The step planner's flight with the boom as it is (reachable._flight_geometric) lands on
    the ground the foothold task plans for, the take-off foothold's plus cg[CG_LAND_DY], as the
    closed form does: from the take-off above, a foothold 2 cm higher shortens the step by
    4.490 mm on the geometric path and 4.498 mm in the closed form (measured; bound 3x the 7.4 um
    between them). While the geometric path ignored CG_LAND_DY it moved by nothing."""
    from pathlib import Path

    from frankctl.build import controller_array
    from frankctl.config.load import load_experiment
    from frankctl.layout import CG_LAND_DY
    from frankctl.planning.reachable import _flight_geometric, flight_backsolve

    cfg, _ = load_experiment(Path(__file__).resolve().parents[2] / "configs" / "step_length.yaml",
                             ["robot.boom_model=geometric"])
    cg, p = controller_array(cfg), cfg.robot.to_array()
    th = 0.069
    Xf = np.array([0.0, 0.543 * math.cos(th), th, 0.02, 0.40, 1.90, -0.8, 0.0])
    x = {}
    for dy in (0.0, 0.02):
        cg[CG_LAND_DY] = dy
        x[dy] = (_flight_geometric(Xf, 0.0, -0.058, cg, p)[0], flight_backsolve(Xf, dy, -0.058, cg, p)[0])
    d_geo, d_closed = x[0.02][0] - x[0.0][0], x[0.02][1] - x[0.0][1]
    assert d_closed < -3e-3  # a higher landing ends the flight sooner: a shorter step (-4.50 mm measured)
    assert abs(d_geo - d_closed) < 2.5e-5, (d_geo, d_closed)  # 7.4 um measured

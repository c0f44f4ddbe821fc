"""frankctl's own plant on a compliant ground (ground.contact: compliant; docs/model.md).

The references are physics that share no code with the plant: energy bookkeeping on a lossless
ground, the plastic stop's loss in the reduced mass, the static sink F/K, a bounce's coefficient
of restitution from the spring-damper's closed-form solution, and the MuJoCo plant (its own
contact solver) on a passive drop and bounce. Figures measured with these tests' own set-ups;
bounds about 3x.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from frankctl.params import load_params
from frankctl.sim.compliant import CS_LD_STOP, CS_LOCKED, CompliantPlant

ROOT = Path(__file__).resolve().parents[2]
FRANK = ROOT / "configs" / "frank.yaml"
LA0 = 0.02
LOSSLESS = dict(b1=0.0, b2=0.0, b3=0.0, f1=0.0, f2=0.0)


def _sea_hold(p, La, Lad):
    """tests/sim/test_mujoco_plant.py's SEA servo: La held at LA0 (2e4 N/m, 750 N s/m), clipped."""
    u = (p.k * (LA0 + p.c_main) + p.k_p * (LA0 + p.c_tension)) / p.gamma + (2e4 * (LA0 - La) - 750.0 * Lad) / p.gamma
    return min(max(u, -p.u_max), p.u_max)


def _run(plant, p, ticks, hold=True):
    """Per tick: (state, normal force, energy, SEA work so far [J], leg on its stop)."""
    rows, work = [], 0.0
    for _ in range(ticks):
        s = plant.state()
        u = _sea_hold(p, s[2], s[9]) if hold else 0.0
        plant.step(u, 0.0)
        # the SEA's force gamma*u is held over the tick, so its work is gamma*u*(La change)
        work += p.gamma * u * (plant.state()[2] - s[2])
        rows.append((plant.state(), plant.contact()[0], plant.energy(), work, plant.cs[CS_LOCKED]))
    return rows


def test_the_tangential_force_is_coulombs_at_the_limit():
    """The ground's tangential spring-damper is clipped to mu*F_n (Coulomb) either way, and below
    the limit it is the spring-damper's own force: a foot 1 mm deep (F_n = K*1e-3 = 50 N at rest)
    pulled 1 cm from its anchor (K*0.01 = 500 N) gets mu*F_n = 40 N; 0.5 mm from it, 25 N."""
    from frankctl.sim.compliant import ground_force

    K, B, mu = 5e4, 200.0, 0.8
    gp = np.array([K, B, mu, 0.0])  # (K, B, mu, the ground's height)
    ft, fn = ground_force(0.01, -1e-3, 0.0, 0.0, 0.0, 1.0, gp)
    assert fn == pytest.approx(50.0) and ft == pytest.approx(-mu * fn)
    ft, fn = ground_force(-0.01, -1e-3, 0.0, 0.0, 0.0, 1.0, gp)
    assert ft == pytest.approx(mu * fn)
    ft, _ = ground_force(5e-4, -1e-3, 0.0, 0.0, 0.0, 1.0, gp)
    assert ft == pytest.approx(-25.0)


def test_energy_is_kept_on_a_lossless_ground_while_the_foot_is_down():
    """No damping anywhere, mu = 100 (the foot sticks), leg at 0.1 rad moving at 0.3 m/s: from
    release through the touch-down until the foot first leaves the ground, E - E0 - W_SEA stays
    within 1.1e-7 J of 54.7 J (measured, 4 substeps a 1 ms tick, the touch-down located inside
    its substep). Bound 3.5e-7 J."""
    p = load_params(FRANK).model_copy(update=LOSSLESS)
    plant = CompliantPlant(p, 5e4, 0.0, 100.0, 1e-3, 4)
    plant.set_flight_state(np.array([0.0, 0.62, 0.1, LA0, 0.3, 0.0, 0.0, 0.0]))
    E0 = plant.energy()
    rows = _run(plant, p, 300)
    fn = np.array([r[1] for r in rows])
    first = int(np.argmax(fn > 0))
    leaves = first + int(np.argmax(fn[first:] == 0))
    assert first > 50 and leaves > first + 5  # a drop, then a stance of several ticks
    assert min(r[0][1] for r in rows[:leaves]) < p.L0 - 0.01  # the leg compressed (14 mm): the free model ran
    dev = np.array([r[2] - E0 - r[3] for r in rows[:leaves]])
    assert np.max(np.abs(dev)) < 3.5e-7


def test_the_leg_stop_loses_the_reduced_mass_energy():
    """The leg's return to its stop is plastic: the hip and the leg share the speed along the leg,
    so the energy lost is 1/2 m_r Ld^2 with m_r = M_h m_l / (M_h + m_l), the closed form of two
    bodies colliding along a line. Measured: the tick's energy jump (SEA work taken out) and the
    closed form agree to 4e-13 J of 0.638 J (the impact is located inside the tick). Bound 1e-8 J."""
    p = load_params(FRANK).model_copy(update=LOSSLESS)
    plant = CompliantPlant(p, 5e4, 0.0, 100.0, 1e-3, 4)
    plant.set_flight_state(np.array([0.0, 0.62, 0.1, LA0, 0.3, 0.0, 0.0, 0.0]))
    rows, prev = [], None
    for _ in range(500):
        rows += _run(plant, p, 1)
        if prev is not None and prev == 0.0 and rows[-1][4] == 1.0:
            break
        prev = rows[-1][4]
    else:
        pytest.fail("the leg never returned to its stop")
    jump = rows[-1][2] - rows[-2][2] - rows[-1][3]  # _run(.., 1): the work of this tick alone
    m_r = p.M_h * p.m_l / (p.M_h + p.m_l)
    Ld = plant.cs[CS_LD_STOP]
    assert Ld > 0.5  # the leg was extending fast
    assert jump == pytest.approx(-0.5 * m_r * Ld ** 2, abs=1e-8)


def test_static_sink_is_the_weight_over_the_stiffness():
    """Standing still (the leg damped, b2 = 200 N s/m, so it settles in 2 s): the foot sinks by
    (W_h + m_l g) / K = 1.71 mm. Measured: equal to rounding (2e-16 m) at 2.5 s. Bound 1e-6 of it."""
    p = load_params(FRANK).model_copy(update={"b2": 200.0})
    K = 5e4
    plant = CompliantPlant(p, K, 200.0, 0.8, 1e-3, 4)
    plant.set_flight_state(np.array([0.0, p.L0 + 0.001, 0.0, LA0, 0.0, 0.0, 0.0, 0.0]))
    _run(plant, p, 2500)
    sink = -plant.foot()[1]
    assert sink == pytest.approx((p.W_h + p.m_l * p.g) / K, rel=1e-6)
    assert abs(plant.state()[6]) < 1e-4  # at rest


def _restitution_closed_form(m, W, K, B, v0):
    """Exit speed of a mass m with weight W striking a spring-damper (K, B) at v0, with the force
    max(0, K*d + B*d'): the under-damped solution about the static sink W/K, up to where the force
    returns to zero."""
    w = math.sqrt(K / m)
    z = B / (2 * math.sqrt(K * m))
    wd = w * math.sqrt(1 - z * z)
    ds = W / K
    A, C = -ds, (v0 - z * w * ds) / wd

    def d(t):
        return ds + math.exp(-z * w * t) * (A * math.cos(wd * t) + C * math.sin(wd * t))

    def dd(t):
        e = math.exp(-z * w * t)
        return e * ((-z * w * A + wd * C) * math.cos(wd * t) + (-z * w * C - wd * A) * math.sin(wd * t))

    # the force first returns to zero after its peak, within the half period
    ts = np.linspace(1e-6, math.pi / wd, 2000)
    f = np.array([K * d(t) + B * dd(t) for t in ts])
    i = int(np.argmax(f < 0))
    t_end = brentq(lambda t: K * d(t) + B * dd(t), ts[i - 1], ts[i])
    return -dd(t_end), d(t_end)


def test_a_bounce_follows_the_spring_dampers_closed_form():
    """A vertical drop of the whole robot with its leg held on its stop (a stiff preload, so hip
    and leg are one mass M_h + m_l of weight W_h + m_l g): the rebound apex is the one of the
    closed-form exit speed, y_td - d_end + v_out^2 / (2 g_eff). Measured: 1.0e-8 m apart (a drop
    from 0.62 m rebounds to 0.5693 m, e = 0.618). Bound 3e-8 m."""
    # c_main 1 m with k_p = k: the carriage's passive rest pushes the leg onto its stop with 1.2 kN
    p = load_params(FRANK).model_copy(update={"c_main": 1.0, "c_tension": 0.0, "k_p": 2389.0})
    K, B = 5e4, 200.0
    La_rest = -p.k * p.c_main / (p.k + p.k_p)
    plant = CompliantPlant(p, K, B, 0.8, 1e-3, 8)
    y0 = 0.62
    plant.set_flight_state(np.array([0.0, y0, 0.0, La_rest, 0.0, 0.0, 0.0, 0.0]))
    rows = _run(plant, p, 700, hold=False)
    assert all(r[4] == 1.0 for r in rows)  # the leg never left its stop: one rigid mass
    y = np.array([r[0][4] for r in rows])
    fn = np.array([r[1] for r in rows])
    first = int(np.argmax(fn > 0))
    after = first + int(np.argmax(fn[first:] == 0))
    i = after + int(np.argmax(np.diff(y[after:]) <= 0))  # the tick nearest the rebound apex
    a, b, c = np.polyfit(np.arange(i - 2, i + 3) * 1e-3, y[i - 2:i + 3], 2)
    apex = c - b * b / (4 * a)
    m, W = p.M_h + p.m_l, p.W_h + p.m_l * p.g
    g_eff = W / m
    v0 = math.sqrt(2 * g_eff * (y0 - p.L0))
    v_out, d_end = _restitution_closed_form(m, W, K, B, v0)
    want = p.L0 - d_end + v_out ** 2 / (2 * g_eff)
    assert 0.4 < v_out / v0 < 0.8  # a damped bounce, not a stick or a lossless one
    assert abs(apex - want) < 3e-8


@pytest.mark.parametrize("other", ["plant.engine=mujoco", "robot.boom_model=geometric"])
def test_contact_compliant_refuses_what_it_does_not_simulate(other):
    """Exit 2, one line naming the key, its value and the rule."""
    from typer.testing import CliRunner

    from frankctl.cli.main import app

    res = CliRunner().invoke(app, ["config", "show", str(ROOT / "configs" / "apex_height.yaml"),
                                   "--set", "ground.contact=compliant", "--set", other])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "ground.contact = 'compliant'" in lines[0] and "Traceback" not in res.output


def test_agrees_with_mujoco_on_a_passive_drop_and_bounce():
    """tests/sim/test_mujoco_plant.py's drop (0.62 m at rest, SEA held, 600 ticks of 1 ms) on the
    default ground (K = 5e4 N/m, B = 200 N s/m, mu = 0.8) against MuJoCo's own contact solver.
    Measured: first rebound apexes 0.59670 m (MuJoCo) and 0.59610 m, 0.61 mm and 6 ticks apart;
    touch-down 1 tick apart, contact 269 and 270 ticks (the foot rings on the ground before the
    leg lifts it); hip heights at most 7.2 mm apart. The peak penetration differs: 2.16 mm in
    MuJoCo, 4.86 mm here, MuJoCo's impedance making its ground stiffer than K (docs/mujoco.md,
    "The contact mapping"). Bounds 3x: 1.8 mm, 18 ticks, 3 ticks, 3 ticks, 22 mm; the
    penetration ratio between 1.5 and 3.5. (With the MuJoCo plant's lateral servo sign wrong, its
    leg tilted by 2 psi, the apexes were 0.07 mm apart: a coincidence of the tilt's shorter drop.)"""
    pytest.importorskip("mujoco")
    from frankctl.sim.mjcf import ContactSpec
    from frankctl.sim.mujoco_plant import MujocoPlant

    p = load_params(FRANK)
    K, B = 5e4, 200.0
    Xf = np.array([0.0, 0.62, 0.0, LA0, 0.0, 0.0, 0.0, 0.0])
    mj = MujocoPlant(p, ContactSpec(K, B, 0.8), 1e-3, 1e-4)
    mj.set_flight_state(Xf)
    fk = CompliantPlant(p, K, B, 0.8, 1e-3, 2)
    fk.set_flight_state(Xf)
    y, fn, pen = {"mj": [], "fk": []}, {"mj": [], "fk": []}, {"mj": [], "fk": []}
    for _ in range(600):
        for name, plant in (("mj", mj), ("fk", fk)):
            s = plant.state()
            plant.step(_sea_hold(p, s[2], s[9]), 0.0)
            y[name].append(plant.state()[4])
            fn[name].append(plant.contact()[0])
            pen[name].append(-plant.foot_bottom_z())
    ya, yb = np.array(y["mj"]), np.array(y["fk"])

    def first_apex(v):
        d = np.diff(v)
        i = int(np.where((d[:-1] > 0) & (d[1:] <= 0))[0][0]) + 1
        return v[i], i

    (a_mj, i_mj), (a_fk, i_fk) = first_apex(ya), first_apex(yb)
    c_mj, c_fk = np.array(fn["mj"]) > 0, np.array(fn["fk"]) > 0
    assert a_mj > 0.55 and a_fk > 0.55  # both bounced
    assert abs(a_mj - a_fk) < 1.8e-3
    assert abs(i_mj - i_fk) <= 18
    assert abs(int(np.argmax(c_mj)) - int(np.argmax(c_fk))) <= 3
    assert abs(int(c_mj.sum()) - int(c_fk.sum())) <= 3
    assert np.max(np.abs(ya - yb)) < 0.022
    assert 1.5 < max(pen["fk"]) / max(pen["mj"]) < 3.5


# --- the controller on it (docs/mujoco.md, "Compliant ground in frankctl's own plant") ----------
# Figures of `python tools/compliant_table.py --plants rigid,compliant,compliant_1e5` (32-33 hops,
# graded by the plant's truth); bounds about 3x.
BEFORE = ["estimator.touchdown_rate=0", "estimator.takeoff_tol_m=0.1", "controller.feedback_ramp_s=0",
          "planner.replan_settled_s=0"]
MUJOCO_LIKE = ["ground.contact=compliant", "ground.stiffness_N_per_m=1e5"]
# the settings of MuJoCo's rules-1-4 residual these figures are compared with (tools/compliant_table.py)
PINNED = ["adaptation.touchdown_speed=false", "controller.feedback_ramp_s=0.06"]


def test_the_pinned_settings_are_the_tables():
    assert f"PINNED = {PINNED!r}".replace("'", '"') in (ROOT / "tools" / "compliant_table.py").read_text()


def _run_config(config, *sets):
    from frankctl.config.load import load_experiment
    from frankctl.experiments.simulate import run_simulation

    cfg, _ = load_experiment(ROOT / "configs" / config, PINNED + list(sets))
    res = run_simulation(cfg, write=False, keep_trace=False)
    return cfg, res


def _apex_pct(cfg, res):
    return float(np.mean([s["apex_error_pct"] for s in res.steps[3:]]))


def _sat_pct(res):
    return 100 * float(np.mean([s["sat_share"] for s in res.steps]))


@pytest.mark.slow
def test_apex_height_on_the_compliant_ground_with_and_without_the_rules():
    """Measured (K = 1e5, MuJoCo's drop): apex error hops 3+ 0.448 % with frankctl's rules, 0.519 %
    without; saturated share of stance 0.9 % against 9.0 % (MuJoCo: 0.208 / 2.086 %, 0.9 / 7.8 %).
    On the default K = 5e4: 1.038 %, 1.3 %. Bounds 3x, and the rules' cut of saturation."""
    cfg, after = _run_config("apex_height.yaml", *MUJOCO_LIKE)
    _, before = _run_config("apex_height.yaml", *MUJOCO_LIKE, *BEFORE)
    _, soft = _run_config("apex_height.yaml", "ground.contact=compliant")
    assert all(r.summary["status"] == "completed" for r in (after, before, soft))
    assert {"foot_slide_mm", "penetration_mm"} <= set(after.steps[0])
    assert 0.15 < _apex_pct(cfg, after) < 1.35
    assert _sat_pct(after) < 2.7
    assert _sat_pct(after) < 0.3 * _sat_pct(before)
    assert _apex_pct(cfg, soft) < 3.1
    assert _sat_pct(soft) < 3.9
    xd = np.array([s["xdot_apex"] for s in after.steps[3:]])
    assert np.all(np.abs(xd - 0.42) < 0.42 * 0.02)


@pytest.mark.slow
def test_the_apex_residual_falls_with_the_grounds_stiffness():
    """Measured (rules on): apex error hops 3+ 1.038, 0.448, 0.213 % at K = 5e4, 1e5, 2e5 N/m
    (MuJoCo's default ground: 0.208 %). Bounds: each stiffer ground at most 0.8x the softer's
    error (measured 0.43x, 0.48x), and K = 2e5's within 3x of 0.213 %."""
    errs = []
    for K in ("5e4", "1e5", "2e5"):
        cfg, res = _run_config("apex_height.yaml", "ground.contact=compliant", f"ground.stiffness_N_per_m={K}")
        errs.append(_apex_pct(cfg, res))
    assert errs[1] < 0.8 * errs[0] and errs[2] < 0.8 * errs[1]
    assert 0.07 < errs[2] < 0.64


@pytest.mark.slow
def test_step_length_on_the_compliant_ground_with_and_without_the_rules():
    """Measured (K = 1e5): mean |S - S_ref| 1.22 mm and 1.0 % saturated with frankctl's rules,
    29.5 mm and 11.8 % without (MuJoCo: 0.91 mm, 3.6 %; 75 mm and a fall). Bounds 3x: 3.7 mm and
    3 %; without the rules above 10 mm."""
    _, after = _run_config("step_length.yaml", *MUJOCO_LIKE)
    _, before = _run_config("step_length.yaml", *MUJOCO_LIKE, *BEFORE)
    e_after = np.nanmean(np.abs([s["step_length_error"] for s in after.steps]))
    e_before = np.nanmean(np.abs([s["step_length_error"] for s in before.steps]))
    assert after.summary["status"] == "completed"
    assert e_after < 3.7e-3
    assert _sat_pct(after) < 3.0
    assert e_before > 10e-3


def test_a_stiffer_linear_ground_follows_mujocos_default_drop():
    """`python tools/compliant_drop_fit.py`: on that drop MuJoCo's default ground (K = 5e4 N/m in
    its mapping) behaves like frankctl's linear ground at K = 2e5 N/m: hip heights 0.54 mm RMS
    apart (max 1.18 mm) against 3.65 mm at K = 5e4, though MuJoCo's foot sinks 0.27 mm under the
    stance load at 300 ms and this one 0.69 mm. Bounds: RMS below 1.6 mm (3x) and below a quarter
    of K = 5e4's (0.15 measured). (With the MuJoCo plant's lateral servo sign wrong, K = 1e5 fitted
    best: its tilted leg made the ground look softer.)"""
    pytest.importorskip("mujoco")
    from frankctl.sim.mjcf import ContactSpec
    from frankctl.sim.mujoco_plant import MujocoPlant

    p = load_params(FRANK)
    Xf = np.array([0.0, 0.62, 0.0, LA0, 0.0, 0.0, 0.0, 0.0])
    plants = {"mj": MujocoPlant(p, ContactSpec(5e4, 200.0, 0.8), 1e-3, 1e-4),
              "5e4": CompliantPlant(p, 5e4, 200.0, 0.8, 1e-3, 2), "2e5": CompliantPlant(p, 2e5, 200.0, 0.8, 1e-3, 4)}
    y = {k: [] for k in plants}
    for k, plant in plants.items():
        plant.set_flight_state(Xf)
        for _ in range(600):
            s = plant.state()
            plant.step(_sea_hold(p, s[2], s[9]), 0.0)
            plant.contact()  # MujocoPlant's lateral servo goes limp on the contact it last saw
            y[k].append(plant.state()[4])
    rms = {k: math.sqrt(np.mean((np.array(y[k]) - np.array(y["mj"])) ** 2)) for k in ("5e4", "2e5")}
    assert rms["2e5"] < 1.6e-3
    assert rms["2e5"] < 0.25 * rms["5e4"]


@pytest.mark.slow
def test_run_hardware_drives_the_compliant_plant_through_emulate_in_lockstep():
    """`frankctl emulate` serves the compliant plant as it serves MuJoCo's (MujocoSimPlant).
    Measured (4 hops): the host's apex estimate within 0.014 mm of the plant's truth, the truth
    within 0.0004 mm of `simulate`'s. Bounds 3x: 0.04 mm, 0.0012 mm."""
    from frankctl.config.load import load_experiment
    from frankctl.experiments.hardware import HardwareOptions, run_hardware
    from frankctl.experiments.simulate import run_simulation
    from frankctl.hardware.emulator import Emulator

    cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml", ["ground.contact=compliant", "commands.hops=4"])
    with Emulator(cfg, clock="lockstep") as em:
        res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(assume_yes=True, write=False))
        truth = list(em.plant.truth_hops)
    sim = run_simulation(cfg, write=False, keep_trace=False)
    assert res.status == "completed" and [t["step"] for t in truth] == [0, 1, 2, 3]
    for host, plant, s in zip(res.steps, truth, sim.steps):
        assert abs(host["h_apex"] - plant["h_apex"]) < 4e-5
        assert abs(plant["h_apex"] - s["h_apex"]) < 1.2e-6

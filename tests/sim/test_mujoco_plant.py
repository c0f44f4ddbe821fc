"""The MuJoCo plant (plant.engine: mujoco; docs/mujoco.md): a second engine, built differently.

The references here are physics, not frankctl's code: a passive drop must fall as gravity says
until the foot meets the floor, MuJoCo and frankctl's own equations must agree on the bounce
where their physics agree (a stiff ground), and the MJCF must load in MuJoCo itself.
Figures measured with the commands in docs/mujoco.md; bounds about 3x.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from frankctl.config.load import load_experiment  # noqa: E402
from frankctl.experiments.simulate import run_simulation  # noqa: E402
from frankctl.params import load_params  # noqa: E402
from frankctl.sim import plant as pl  # noqa: E402
from frankctl.sim.mjcf import ContactSpec, mjcf_xml  # noqa: E402
from frankctl.sim.mujoco_plant import MujocoPlant  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
FRANK = ROOT / "configs" / "frank.yaml"
LA0 = 0.02


def _sea_hold(p, La, Lad):
    """The same SEA servo on both plants: La held at LA0 against the springs (2e4 N/m, 750 N s/m)."""
    u_hold = (p.k * (LA0 + p.c_main) + p.k_p * (LA0 + p.c_tension)) / p.gamma
    return u_hold + (2e4 * (LA0 - La) - 750.0 * Lad) / p.gamma


def _drop(p, contact, ticks=1500):
    """Hip height per 1 ms tick of a drop from 0.62 m at rest, MuJoCo and frankctl side by side."""
    Xf = np.array([0.0, 0.62, 0.0, LA0, 0.0, 0.0, 0.0, 0.0])
    mj = MujocoPlant(p, contact, 1e-3, 1e-4)
    mj.set_flight_state(Xf)
    parr = p.to_array()
    ps = np.zeros(pl.PS_LEN)
    ps[pl.PS_XF:pl.PS_XF + 8] = Xf
    sg = np.zeros(pl.SG_LEN)
    sg[pl.SG_DT], sg[pl.SG_SUBSTEPS], sg[pl.SG_TH_MAX] = 1e-3, 4, 1.0
    sg[pl.SG_STANCE_MAX] = sg[pl.SG_FLIGHT_MAX] = 9.0
    hs = np.zeros(pl.HS_LEN)
    y_mj, y_fk, td_mj, td_fk = [], [], None, None
    for k in range(ticks):
        sm, sf = mj.state(), pl.true_outputs(ps, parr)
        mj.step(_sea_hold(p, sm[2], sm[9]), 0.0)
        pl.integrate_tick(ps, _sea_hold(p, sf[2], sf[9]), 0.0, sg, parr, hs)
        y_mj.append(mj.state()[4])
        y_fk.append(pl.true_outputs(ps, parr)[4])
        if td_mj is None and mj.contact()[0] > 0.0:
            td_mj = k
        if td_fk is None and int(ps[pl.PS_PHASE]) == 1:
            td_fk = k
    return np.array(y_mj), np.array(y_fk), td_mj, td_fk


def _apexes(y):
    d = np.diff(y)
    i = np.where((d[:-1] > 0) & (d[1:] <= 0))[0] + 1
    return y[i], i


def test_exported_mjcf_loads_in_mujoco_with_table_i_masses(tmp_path):
    from typer.testing import CliRunner

    from frankctl.cli.main import app

    out = tmp_path / "frank.xml"
    res = CliRunner().invoke(app, ["export", "mjcf", str(FRANK), "--out", str(out)])
    assert res.exit_code == 0, res.output
    m = mujoco.MjModel.from_xml_path(str(out))
    p = load_params(FRANK)
    # body, leg and boom, and nothing else of weight (the servo frames carry 1e-5 kg each)
    assert sum(m.body_mass) == pytest.approx(p.m_s + p.m_l + p.m_B, abs=1e-4)
    names = {m.joint(i).name for i in range(m.njnt)}
    assert names == {"yaw", "pitch", "hip_perp", "hip", "leg", "sea"}
    # the reflected actuator mass is the SEA joint's armature, not a body's weight
    assert m.dof_armature[m.joint("sea").dofadr[0]] == pytest.approx(p.m_e)
    again = CliRunner().invoke(app, ["export", "mjcf", str(FRANK), "--out", str(out)])
    assert again.exit_code == 2 and "exists" in again.output


def test_free_fall_meets_the_floor_when_gravity_says():
    """Foot 77 mm above the floor at rest: contact after sqrt(2 h / g_eff) on both engines,
    g_eff = W_h / M_h with the boom's rod inertia (MuJoCo's rod, frankctl's M_h, W_h)."""
    p = load_params(FRANK)
    _, _, td_mj, td_fk = _drop(p, ContactSpec(1e6, 1500.0, 0.8), ticks=200)
    h = 0.62 - p.L0
    # the leg's weight hangs on the stop; the whole robot falls with the boom's inertia
    g_eff = (p.W_h + p.m_l * p.g) / (p.M_h + p.m_l)
    t_expected_ms = 1e3 * math.sqrt(2 * h / g_eff)
    assert abs(td_mj - t_expected_ms) <= 1.5
    assert abs(td_fk - t_expected_ms) <= 1.5


@pytest.mark.parametrize("ground_y", [0.02, -0.02])
def test_a_raised_or_lowered_floor_is_met_when_gravity_says(ground_y):
    """The floor moved to a foothold's height (rough ground, ground.kind: random) is where the foot
    lands: before the floor was a mocap body, MuJoCo kept a static geom where the MJCF put it and
    every hop landed at 0. Reference as above, with the fall h - ground_y."""
    p = load_params(FRANK)
    mj_plant = MujocoPlant(p, ContactSpec(1e6, 1500.0, 0.8), 1e-3, 1e-4)
    mj_plant.set_ground(ground_y)
    mj_plant.set_flight_state(np.array([0.0, 0.62, 0.0, LA0, 0.0, 0.0, 0.0, 0.0]))
    td = None
    for k in range(400):
        sm = mj_plant.state()
        mj_plant.step(_sea_hold(p, sm[2], sm[9]), 0.0)  # the SEA held as in _drop
        if mj_plant.contact()[0] > 0.0:
            td = k
            break
    g_eff = (p.W_h + p.m_l * p.g) / (p.M_h + p.m_l)
    assert abs(td - 1e3 * math.sqrt(2 * (0.62 - p.L0 - ground_y) / g_eff)) <= 1.5


def test_mujoco_and_frankctl_agree_on_a_drop_and_bounce_on_stiff_ground():
    """Measured (K = 1e6 N/m, B = 1500 N s/m): first rebound apex 0.5938 m (MuJoCo) against
    0.5964 m (frankctl), 2.7 mm apart; the apexes 1 tick apart. Bounds 8 mm and 3 ticks."""
    p = load_params(FRANK)
    y_mj, y_fk, _, _ = _drop(p, ContactSpec(1e6, 1500.0, 0.8), ticks=600)
    (a_mj, i_mj), (a_fk, i_fk) = _apexes(y_mj), _apexes(y_fk)
    assert len(a_mj) >= 1 and len(a_fk) >= 1
    assert a_mj[0] > 0.55  # it did bounce: most of the drop's energy came back
    assert abs(a_mj[0] - a_fk[0]) < 0.008
    assert abs(int(i_mj[0]) - int(i_fk[0])) <= 3


def test_geometric_boom_agrees_with_mujoco_on_a_drop_and_bounce_on_stiff_ground():
    """robot.boom_model: geometric against MuJoCo's rod on hinges (K = 1e6 N/m, B = 1500 N s/m),
    600 ticks (1 ms) from 0.62 m at rest. Measured: hip heights at most 2.66 mm apart (RMS 1.33 mm)
    over the drop and the bounce, first rebound apexes 0.596000 m (MuJoCo) and 0.596440 m, 0.44 mm
    apart, 2 ticks apart (the effective boom: 2.82 mm, 0.44 mm; a vertical drop from near the
    pivot's height barely tells the two apart). Bounds 3x: 8 mm, 1.3 mm, 3 ticks."""
    p = load_params(FRANK).model_copy(update={"boom_model": "geometric"})
    y_mj, y_fk, _, _ = _drop(p, ContactSpec(1e6, 1500.0, 0.8), ticks=600)
    (a_mj, i_mj), (a_fk, i_fk) = _apexes(y_mj), _apexes(y_fk)
    assert len(a_mj) >= 1 and len(a_fk) >= 1
    assert a_mj[0] > 0.55  # it did bounce
    assert np.max(np.abs(y_mj - y_fk)) < 0.008
    assert abs(a_mj[0] - a_fk[0]) < 0.0013
    assert abs(int(i_mj[0]) - int(i_fk[0])) <= 3


def test_contact_mapping_sets_the_foot_transient():
    """ContactSpec -> MuJoCo's (timeconst, dampratio): omega = sqrt(K/m), zeta = B/(2 sqrt(K m))."""
    c = ContactSpec(5e4, 200.0, 0.8)
    tc, zeta = c.solref(0.548)
    omega = math.sqrt(5e4 / 0.548)
    assert zeta == pytest.approx(200.0 / (2 * math.sqrt(5e4 * 0.548)))
    assert tc == pytest.approx(1.0 / (0.95 * omega * zeta))
    with pytest.raises(ValueError, match="time constant"):
        mjcf_xml(load_params(FRANK), ContactSpec(1e8, 10.0, 0.8), timestep_s=1e-3)


def _mj_run(config: str, hops: int, *extra: str):
    cfg, _ = load_experiment(ROOT / "configs" / config, ["plant.engine=mujoco", f"commands.hops={hops}", *extra])
    return run_simulation(cfg, write=False, keep_trace=False)


def test_apex_height_on_mujoco_within_three_times_measured():
    """Measured (8 hops, defaults): apex error hops 3+ 0.156 % (0.255 % without
    adaptation.touchdown_speed, 0.645 % also without the settled-foot re-plan), forward speed
    0.417-0.425 m/s, the foot's sink 2.25 mm."""
    res = _mj_run("apex_height.yaml", 8)
    assert res.summary["status"] == "completed"
    err = np.array([s["apex_error_pct"] for s in res.steps])
    assert err[3:].mean() < 0.47
    xd = np.array([s["xdot_apex"] for s in res.steps])[3:]
    assert np.all(np.abs(xd - 0.42) < 0.42 * 0.03)
    assert {"foot_slide_mm", "penetration_mm"} <= set(res.steps[0])
    assert 0.75 < np.mean([s["penetration_mm"] for s in res.steps]) < 6.8  # 2.25 mm measured


def test_step_length_on_mujoco_holds_with_the_touchdown_rules():
    """Measured (10 hops, the RLS still learning: 0.84 mm over the config's 33): mean |S - S_ref|
    1.58 mm (1.92 mm with the 60 ms feedback ramp); with the first contact taken as the
    touch-down, any contact loss as a take-off and no feedback ramp (before them) 83 mm and a fall
    after 5 hops."""
    res = _mj_run("step_length.yaml", 10)
    e = np.array([s["step_length_error"] for s in res.steps], dtype=float)
    assert res.summary["status"] == "completed" and len(res.steps) == 10
    assert np.nanmean(np.abs(e)) < 0.0047


def test_geometric_boom_shortens_the_step_length_error_on_mujoco():
    """docs/mujoco.md's boom table: the controller's geometric boom (its flight, take-off and
    step-length planner's flight on the sphere) against MuJoCo's rod. Measured (step_length.yaml,
    10 hops, its 100 ms feedback ramp): mean |S - S_ref| 1.47 mm geometric, 1.58 mm effective.
    Bounds: 3x, 4.4 mm, and below the effective model's (the table's claim)."""
    res = {m: _mj_run("step_length.yaml", 10, f"robot.boom_model={m}") for m in ("effective", "geometric")}
    e = {m: np.nanmean(np.abs([s["step_length_error"] for s in r.steps])) for m, r in res.items()}
    assert all(r.summary["status"] == "completed" for r in res.values())
    assert e["geometric"] < 4.4e-3
    assert e["geometric"] < e["effective"]


def test_feedback_ramp_cuts_saturation_on_compliant_ground():
    """Measured (8 hops): saturated share of stance 0.96 % with the 60 ms ramp, 10.5 % without."""
    ramp = _mj_run("apex_height.yaml", 8)
    none = _mj_run("apex_height.yaml", 8, "controller.feedback_ramp_s=0")
    s_ramp = np.mean([s["sat_share"] for s in ramp.steps])
    s_none = np.mean([s["sat_share"] for s in none.steps])
    assert s_ramp < 0.3 * s_none


def test_a_lightly_damped_ground_is_what_costs_precision():
    """docs/robustness.md's physics sweep: the ground's damping decides most. Measured (12 hops)
    before the settled-foot re-plan: apex error hops 3+ 0.58 % and 3.9 % of stance saturated at
    100 N s/m, 0.32 % and 1.0 % at 400 N s/m; with it the apex errors were 0.30 % and 0.25 %: the
    re-plan takes most of the soft ground's apex cost, not its saturation. With apex_height.yaml's
    defaults now (the re-plan and adaptation.touchdown_speed, the MuJoCo plant's lateral servo
    fixed): 0.187 % and 3.6 %, 0.115 % and 0.86 %."""
    soft = _mj_run("apex_height.yaml", 12, "ground.damping_Ns_per_m=100")
    firm = _mj_run("apex_height.yaml", 12, "ground.damping_Ns_per_m=400")
    e = {k: np.mean([s["apex_error_pct"] for s in r.steps[3:]]) for k, r in (("soft", soft), ("firm", firm))}
    sat = {k: np.mean([s["sat_share"] for s in r.steps]) for k, r in (("soft", soft), ("firm", firm))}
    assert e["soft"] > 1.05 * e["firm"]  # 1.63 measured; the direction, with room for the hop-to-hop spread
    assert sat["soft"] > 2.0 * sat["firm"]


def test_run_hardware_drives_the_mujoco_plant_through_emulate_in_lockstep():
    """The same experiment over the wire: the host's hop records and the plant's own truth agree
    (the host's estimate is what run-hardware reports; the emulator keeps the truth)."""
    from frankctl.experiments.hardware import HardwareOptions, run_hardware
    from frankctl.hardware.emulator import Emulator

    cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml", ["plant.engine=mujoco", "commands.hops=4"])
    with Emulator(cfg, clock="lockstep") as em:
        res = run_hardware(cfg, cfg.link.with_port(em.url), HardwareOptions(assume_yes=True, write=False))
        truth = list(em.plant.truth_hops)
    assert res.status == "completed" and len(res.steps) == 4
    assert [t["step"] for t in truth] == [0, 1, 2, 3]
    for host, plant in zip(res.steps, truth):
        # measured: the host's estimated apex 0.014-0.026 mm below the plant's (bound 0.08 mm)
        assert abs(host["h_apex"] - plant["h_apex"]) < 8e-5


def test_settled_foot_height_is_where_the_foot_leaves(monkeypatch):
    """The settled-foot re-plan's premise (planner.replan_settled_s, docs/mujoco.md): the foot
    height read at the touch-down is mid-transient, the one averaged 15-30 ms later is where the
    foot leaves the ground. Measured (6 hops, apex_height.yaml): |read - at take-off| 1.13 mm at
    the touch-down, 0.16 mm settled."""
    from frankctl import layout as lay
    from frankctl.experiments import planners

    rec = {}
    orig = planners.ApexHeightPlanner.plan_settled

    def spy(self, ctrl, hop, plan):
        y_td = ctrl.est[lay.E_FOOTY]
        info = orig(self, ctrl, hop, plan)
        rec[hop] = (y_td, ctrl.est[lay.E_FOOTY])
        return info

    monkeypatch.setattr(planners.ApexHeightPlanner, "plan_settled", spy)
    cfg, _ = load_experiment(ROOT / "configs" / "apex_height.yaml", ["plant.engine=mujoco", "commands.hops=6"])
    tr = run_simulation(cfg, write=False, keep_trace=True).trace
    assert sorted(rec) == list(range(6))
    e_td, e_settled = [], []
    for hop, (y_td, y_settled) in rec.items():
        j = np.where((tr["step"] == hop) & (tr["phase"] == 1))[0][-1]
        y_to = tr["y"][j] - tr["L"][j] * np.cos(tr["theta"][j])
        e_td.append(abs(y_td - y_to))
        e_settled.append(abs(y_settled - y_to))
    assert np.mean(e_td) > 0.4e-3          # the transient is there to correct (1.13 mm measured)
    assert np.mean(e_settled) < 0.5e-3     # 0.16 mm measured
    assert np.mean(e_settled) < 0.4 * np.mean(e_td)


def test_step_length_feedback_ramp_covers_the_faster_touchdown():
    """step_length.yaml's 100 ms ramp against the 60 ms default: its touch-downs close the leg at
    1.7-2.4 m/s (apex runs 1.2-1.5), and with 60 ms the current saturated 13-19 ms into stance
    as the foot bounced. Measured (8 hops): saturated share of stance 1.08 % with 100 ms, 3.35 %
    with 60 ms."""
    ramp = _mj_run("step_length.yaml", 8)
    short = _mj_run("step_length.yaml", 8, "controller.feedback_ramp_s=0.06")
    assert ramp.summary["status"] == "completed"
    assert ramp.summary["sat_share"] < 0.032
    assert ramp.summary["sat_share"] < 0.5 * short.summary["sat_share"]


@pytest.mark.slow
def test_touchdown_speed_in_the_fit_takes_the_apex_error_under_the_target():
    """adaptation.touchdown_speed (apex_height.yaml's default) against the fit on the target alone.
    Measured (32 hops): apex error hops 3+ 0.111 % with it, 0.163 % without (0.093 %, 0.208 % with
    the MuJoCo plant's lateral servo sign wrong, docs/mujoco.md); the issue's target is 0.15 %."""
    res = {v: _mj_run("apex_height.yaml", 32, f"adaptation.touchdown_speed={v}") for v in ("true", "false")}
    e = {v: np.mean([s["apex_error_pct"] for s in r.steps[3:]]) for v, r in res.items()}
    assert all(r.summary["status"] == "completed" for r in res.values())
    assert e["true"] < 0.15
    assert e["true"] < 0.85 * e["false"]  # 0.68 measured
    xd = np.array([s["xdot_apex"] for s in res["true"].steps])[3:]
    assert np.all(np.abs(xd - 0.42) < 0.42 * 0.03)


@pytest.mark.slow
def test_touchdown_speed_in_the_step_fit_takes_the_step_error_under_the_target():
    """adaptation.touchdown_speed on the step-length channel (step_length.yaml's default): the
    step's shortfall against its plan follows the landing of the stance that made it. Measured
    (33 hops): mean |S - S_ref| 0.84 mm with it, 1.62 mm without; the issue's target is 1.0 mm.
    Without the fit's third term wired to the step channel the two runs are the same."""
    res = {v: _mj_run("step_length.yaml", 33, f"adaptation.touchdown_speed={v}") for v in ("true", "false")}
    e = {v: np.nanmean(np.abs([s["step_length_error"] for s in r.steps])) for v, r in res.items()}
    assert all(r.summary["status"] == "completed" for r in res.values())
    assert e["true"] < 1.0e-3
    assert e["true"] < 0.75 * e["false"]  # 0.52 measured
    assert res["true"].summary["sat_share"] < 0.02


@pytest.mark.slow
def test_most_of_the_realistic_step_error_is_the_configs_not_the_plants():
    """docs/mujoco.md, "What is still open": step_length_realistic.yaml's noise, mismatch and rough
    ground cost most of its step error on either engine. Measured (33 hops, seeds 0 and 1): mean
    |S - S_ref| 4.51, 3.62 mm on frankctl's plant, 5.44, 6.16 mm on MuJoCo (ratio 0.70)."""
    err = {}
    for engine in ("frankctl", "mujoco"):
        e = []
        for seed in (0, 1):
            cfg, _ = load_experiment(ROOT / "configs" / "step_length_realistic.yaml",
                                     [f"plant.engine={engine}", f"seed={seed}"])
            res = run_simulation(cfg, write=False, keep_trace=False)
            assert res.summary["status"] != "fell"
            e.append(res.summary["step_length_abs_error_mean"])
        err[engine] = np.mean(e)
    assert err["frankctl"] > 0.6 * err["mujoco"]
    assert err["mujoco"] < 3 * 5.2e-3

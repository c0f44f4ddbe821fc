"""Mutation check: plausible bugs in the core, each of which its named tests must catch.

    python tools/mutants.py [--jobs 2] [--only NAME ...] [--list] [--fresh-cache]

Each mutant is a list of exact (file, old text, new text) edits, applied to a private copy of
the repository, and names the tests that must catch it; only those tests run on it. A mutant is
*killed* when one of its named tests fails, *survives* when they all pass, and is an *error*
when the edit no longer applies (the code moved: the table below needs updating, which is
better than a mutant that silently stops testing anything), the tests time out or pytest cannot
run them (a collection error says nothing about the mutant). The script prints a table and
exits 1 unless every mutant is killed.

The baseline: every test any selected mutant names runs first on the unmutated copy and must
pass (a test that already fails would "kill" every mutant naming it); a timeout there is an
error too.

Why a copy and not an in-place edit: other work may be running in the tree, and a crash here
must never leave a mutated core behind. Each worker slot keeps one copy path so numba's on-disk
cache (keyed by frankctl/__init__.py on the hash of every compiled source) is reused between
mutants that do not touch compiled code, and never shared with the developer's own cache.

To update after a refactor: edit MUTANTS (one entry per mutant, nothing else refers to them).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

REGENERATE = [sys.executable, "-m", "frankctl.model.derive"]


@dataclass(frozen=True)
class Mutant:
    name: str
    why: str
    edits: tuple[tuple[str, str, str], ...]   # (path, old, new): old must occur exactly once
    tests: tuple[str, ...] = ()               # run first: where we expect the kill
    post: tuple[str, ...] = ()                # a command run in the copy after the edits


# Tests earlier runs recorded as the first to kill a mutant, outside the tests it named
# (docs/results-history.md: until issue 23 every mutant also ran the fast tests, and any failure
# counted). Named here so the stricter rule credits them; golden-snapshot kills are not
# carried over (a regression kill is not a physics one, tests/sim/test_golden.py).
ALSO_NAMED = {
    "boom_inertia_half": ("tests/sim/test_reference_agreement.py", "tests/model/test_eom_by_hand.py"),
    "boom_weight_third": ("tests/model/test_eom_by_hand.py",),
    "sensor_delay_off_by_one": ("tests/sim/test_reference_agreement.py", "tests/estimation/test_estimator_on_trace.py"),
    "pfl_kdd_error_sign": ("tests/sim/test_reference_agreement.py", "tests/estimation/test_estimator_on_trace.py"),
    "current_not_clipped": ("tests/model/test_eom_by_hand.py", "tests/estimation/test_estimator_on_trace.py"),
    "raibert_sign": ("tests/model/test_eom_by_hand.py", "tests/experiments/test_baseline.py"),
    "apex_plan_ignores_thetad_to": ("tests/experiments/test_apex_height.py", "tests/estimation/test_estimator_on_trace.py"),
    "symmetry_plain_gravity": ("tests/planning/test_symmetry_takeoff.py",),
    "pfl_full_to_reduced": ("tests/estimation/test_estimator_on_trace.py",),
    "rk4_weights": ("tests/estimation/test_estimator_on_trace.py",),
    "event_location_coarse": ("tests/estimation/test_estimator_on_trace.py",),
    "device_horizon_count_misses_entry_1": ("tests/hardware/test_hw_horizon_device.py",),
}


def M(name, why, edits, tests=(), post=()):
    tests = tuple(tests) + tuple(t for t in ALSO_NAMED.get(name, ()) if t not in tests)
    return Mutant(name, why, tuple(edits), tests, tuple(post))


PFL = "frankctl/control/pfl.py"
GAINS = "frankctl/control/gains.py"
EST = "frankctl/estimation.py"
PLANT = "frankctl/sim/plant.py"
DERIVE = "frankctl/model/derive.py"
INTEG = "frankctl/model/integrate.py"
HYBRID = "frankctl/model/hybrid.py"
PARAMS = "frankctl/params.py"
APEX = "frankctl/planning/apex.py"
REF = "frankctl/control/reference.py"
SERVOS = "frankctl/control/servos.py"
TD = "frankctl/control/touchdown.py"
DEVICE = "frankctl/hardware/device.py"
HOST_LINK = "frankctl/hardware/link.py"
HW_ROBOT = "frankctl/hardware/robot.py"
HORIZON = "frankctl/control/horizon.py"
FIRMWARE = "firmware/core/frank.c"
CDEV = "tests/hardware/test_hw_cdevice.py"
ADAPT = "frankctl/control/adaptation.py"
HOP = "frankctl/planning/hop.py"
PLANNERS = "frankctl/experiments/planners.py"
GFORMAT = "frankctl/gformat.py"
GFORMAT_TEST = "tests/runs/test_gformat.py"
RUNS = "frankctl/runs/writers.py"
WRITER_TEST = "tests/runs/test_trace_writer.py"
STEPLEN = "frankctl/planning/step_length.py"
SLIP = "frankctl/planning/slip.py"
SWEEPRUN = "frankctl/sweep/run.py"
ROBUST = "tests/experiments/test_robustness.py"
CONFIG = "frankctl/config/schema.py"
CONFIG_LOAD = "frankctl/config/load.py"
HW_CLI = "frankctl/cli/hardware_cmd.py"
HW_RUN = "frankctl/experiments/hardware.py"

SUMMARY = "frankctl/experiments/summary.py"
LOOP = "frankctl/experiments/loop.py"
SIM_ROBOT = "frankctl/sim/robot.py"
ARRAYS = "frankctl/build.py"
SPEC = "frankctl/sweep/spec.py"
UNCERT = "frankctl/sysid/uncertainty.py"
PROTOCOL = "frankctl/hardware/protocol.py"
RUNDIR = "frankctl/report/rundir.py"
COMPLIANT = "frankctl/sim/compliant.py"
LOOKAHEAD = "frankctl/planning/lookahead.py"
TERRAIN = "frankctl/terrain.py"
METRICS_TEST = "tests/experiments/test_step_metrics.py"
TRUTH_TEST = "tests/experiments/test_no_plant_truth.py"

E2E = "tests/experiments/test_bounds.py"
PAPER_FIGS = "frankctl/report/paper_figures.py"
LINK_FIGS = "frankctl/report/link_figures.py"
TABLES = "frankctl/report/tables.py"
SWEEPFIG = "frankctl/report/sweep_figures.py"
FIGS_TEST = "tests/report/test_figures.py"

MUTANTS: list[Mutant] = [
    # --- the table -----------------------------------------------------------------
    M("pfl_full_to_reduced", "full PFL replaced by the reduced one",
      [(PFL, "return eq.pfl_full(th, L, La, thd, Ld, Lad, 0.0, p)", "return eq.pfl_reduced(L, La, Ld, Lad, p)")],
      [E2E]),
    M("pfl_no_feedforward", "the L'''' reference feed-forward dropped",
      [(PFL, "v = (cg[CG_FF] * r4 +", "v = (0.0 * r4 +")], [E2E]),
    M("est_touchdown_at_sample", "estimator places touch-down at the sample time",
      [(EST, "if dt > 0.0 and g0 > 0.0 and g1 <= 0.0:", "if False:")], ["tests/estimation", E2E]),
    M("est_takeoff_at_sample", "estimator places take-off at the sample time",
      [(EST, "if dt > 0.0 and g0 < 0.0 and g1 >= 0.0:", "if False:")], ["tests/estimation", E2E]),
    M("gains_kddd_no_factor_2", "Kddd without the factor 2",
      [(GAINS, "Kddd=p3 + p4 + 2 * zeta * omega_n", "Kddd=p3 + p4 + zeta * omega_n")], ["tests/control"]),
    M("sensor_delay_ignored", "sensor delay ignored",
      [(PLANT, "d = min(int(sc[SC_DELAY + c]), k, RING - 1)", "d = 0")], ["tests/sim/test_sensors.py"]),
    M("sensor_quantisation_removed", "encoder quantisation removed",
      [(PLANT, "if res > 0.0:\n            v = math.floor", "if res < 0.0:\n            v = math.floor")],
      ["tests/sim/test_sensors.py"]),
    M("flight_b3_sign", "sign of the flight b3 term flipped in derive.py, module regenerated",
      # the effective model's flight (its return simplifies; the geometric one's has the same Q)
      [(DERIVE, 'Q = [0, 0, p["N"] * p["K_t"] * u_hip - p["b3"] * thd, p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * '
                's_fric(Lad)]\n    qdd, _ = _lagrange(T, V, Q, q, qd)\n    return T, V, [sp.simplify(e) for e in qdd]',
        'Q = [0, 0, p["N"] * p["K_t"] * u_hip + p["b3"] * thd, p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * '
        's_fric(Lad)]\n    qdd, _ = _lagrange(T, V, Q, q, qd)\n    return T, V, [sp.simplify(e) for e in qdd]')],
      ["tests/model/test_eom_by_hand.py"], REGENERATE),
    M("rk4_weights", "RK4 weights (1, 2, 1.99, 1.01) in the stance step every loop runs",
      [(INTEG, "x3 + s * (a1 + 2.0 * a2 + 2.0 * a3 + a4)", "x3 + s * (a1 + 2.0 * a2 + 1.99 * a3 + 1.01 * a4)"),
       (INTEG, "x4 + s * (b1 + 2.0 * b2 + 2.0 * b3 + b4)", "x4 + s * (b1 + 2.0 * b2 + 1.99 * b3 + 1.01 * b4)"),
       (INTEG, "x5 + s * (c1 + 2.0 * c2 + 2.0 * c3 + c4)", "x5 + s * (c1 + 2.0 * c2 + 1.99 * c3 + 1.01 * c4)")],
      ["tests/model/test_rk4_scalar.py", "tests/sim/test_reference_agreement.py"]),
    # --- physics ---------------------------------------------------------------------------
    M("stance_b2_sign", "stance leg friction b2 with the wrong sign, module regenerated",
      # the effective model's stance (the one whose _lagrange keeps M); the geometric one repeats Q
      [(DERIVE, '-p["b2"] * Ld - p["f2"] * s_fric(Ld),\n         p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * '
                's_fric(Lad)]\n    qdd, M = _lagrange(',
        '+p["b2"] * Ld - p["f2"] * s_fric(Ld),\n         p["gamma"] * u_leg - p["b1"] * Lad - p["f1"] * '
        's_fric(Lad)]\n    qdd, M = _lagrange(')],
      ["tests/model/test_eom_by_hand.py"], REGENERATE),
    M("touchdown_drops_leg_spin", "touch-down map drops the leg's own angular momentum J_l*thd",
      [(HYBRID, "thd_plus = (M_h * L0 * v_t + m_l * d_l * v_lc_t + J_l * thd)",
        "thd_plus = (M_h * L0 * v_t + m_l * d_l * v_lc_t)")], ["tests/model"]),
    M("takeoff_no_mass_sharing", "take-off map: the body keeps its radial speed (leg mass ignored)",
      [(HYBRID, "v_r = M_h * Xs[4] / (M_h + m_l)", "v_r = Xs[4]")], ["tests/model"]),
    M("contact_guard_vertical_leg", "flight contact guard ignores the leg angle",
      [(INTEG, "return X[1] - p[P_L0] * math.cos(X[2]) - ground_y", "return X[1] - p[P_L0] - ground_y")],
      ["tests/model", "tests/sim"]),
    M("event_location_coarse", "event location stops at 1 ms instead of 1e-12 s",
      [(INTEG, "if gm == 0.0 or b - a < 1e-12:", "if gm == 0.0 or b - a < 1e-3:")],
      ["tests/sim/test_reference_agreement.py"]),
    M("boom_inertia_half", "boom adds m_B/2 instead of m_B/3 inertia at the hip",
      [(PARAMS, "return self.m_s + (self.m_B / 3 if self.boom else 0.0)",
        "return self.m_s + (self.m_B / 2 if self.boom else 0.0)")], ["tests/model/test_params_spec.py"]),
    M("boom_weight_third", "boom adds m_B*g/3 instead of m_B*g/2 weight at the hip",
      [(PARAMS, "return (self.m_s + (self.m_B / 2 if self.boom else 0.0)) * self.g",
        "return (self.m_s + (self.m_B / 3 if self.boom else 0.0)) * self.g")], ["tests/model/test_params_spec.py"]),
    # --- sensors and estimator -------------------------------------------------------------
    M("sensor_delay_off_by_one", "sensor ring read one tick too old",
      [(PLANT, "v = ring[(k - d) % RING, c]", "v = ring[(k - d - 1) % RING, c]")], ["tests/sim/test_sensors.py"]),
    M("est_touchdown_full_period", "after the located touch-down the estimator propagates a whole period",
      [(EST, "Xs = rk4_step(STANCE, Xs, u_leg, u_hip, dt - m, p)", "Xs = rk4_step(STANCE, Xs, u_leg, u_hip, dt, p)")],
      ["tests/estimation", E2E]),
    M("est_stale_current", "estimator propagates with zero current instead of the applied one",
      [(EST, "u_leg, u_hip = est[E_ULEG], est[E_UHIP]", "u_leg, u_hip = 0.0, est[E_UHIP]")], ["tests/estimation", E2E]),
    # --- controller --------------------------------------------------------------------------
    M("pfl_kdd_error_sign", "PFL: the Kdd term on (Ldd - Ldd_ref) instead of (Ldd_ref - Ldd)",
      [(PFL, "cg[CG_KDD] * (r2 - Ldd)", "cg[CG_KDD] * (Ldd - r2)")], [E2E]),
    M("current_not_clipped", "PFL current not saturated at u_max",
      [(SERVOS, "return min(max(u, -u_max), u_max)", "return u")], ["tests/experiments/test_apex_height.py"]),
    M("raibert_sign", "eq. 6 with the speed error's sign flipped",
      [(TD, "th = theta0 + K * (xdot_r - xdot_hip)", "th = theta0 - K * (xdot_r - xdot_hip)")], [E2E]),
    # --- planners ----------------------------------------------------------------------------
    M("apex_plan_ignores_thetad_to", "model-exact apex planner ignores thetad at take-off",
      [(APEX, "Xs_to[3], Xs_to[4], Xs_to[5] = thd_to, ref[R_LD_TO], 0.0",
        "Xs_to[3], Xs_to[4], Xs_to[5] = 0.0, ref[R_LD_TO], 0.0")], [E2E]),
    M("symmetry_plain_gravity", "eq. 7 planner uses g instead of the boom's effective gravity",
      [(APEX, "g_eff = (p[P_W_h] + m_l * p[P_g]) / (M_h + m_l)", "g_eff = p[P_g]")], [E2E]),
    M("reference_no_preload", "closed-form stance reference drops the main-spring preload",
      [(REF, "ref[R_C] = p[P_L0] + p[P_c_main] - p[P_W_h] / p[P_k]", "ref[R_C] = p[P_L0] - p[P_W_h] / p[P_k]")],
      ["tests/planning", E2E]),
    M("reference_blend_jerk_scale", "blend polynomial's third derivative scaled by 1/T^2 instead of 1/T^3",
      [(REF, "Lddd += d3 / T ** 3", "Lddd += d3 / T ** 2")], ["tests/planning", E2E]),
    # --- protocol limits ---------------------------------------------------------------------
    M("device_leg_current_unclamped", "firmware does not clamp the leg current to u_max",
      [(DEVICE, "return max(-lim, min(lim, entry[0])), max(-lim, min(lim, entry[1]))",
        "return entry[0], max(-lim, min(lim, entry[1]))")],
      ["tests/hardware/test_hw_device.py", "tests/hardware/test_hw_safety.py"]),
    M("device_watchdog_double", "firmware watchdog trips after twice its period",
      [(DEVICE, "if self.armed and now_us > self.deadline_us:",
        "if self.armed and now_us > self.deadline_us + self.watchdog_us:")],
      ["tests/hardware/test_hw_device.py", "tests/hardware/test_hw_safety.py"]),
    M("device_horizon_deadline_from_arrival", "firmware watchdog ignores the horizon's length (trips mid-horizon)",
      [(DEVICE, "self.deadline_us += (h - lag) * self.tick_us", "self.deadline_us += 0 * (h - lag)")],
      ["tests/hardware/test_hw_horizon_device.py"]),
    M("host_horizon_entries_unclamped", "host sends horizon entries without its u_max clamp",
      [(HOST_LINK, "h_mA = np.clip(np.rint(np.clip(h, -lim_A, lim_A) * MA_PER_A), -lim_mA, lim_mA).astype(np.int64)",
        "h_mA = np.rint(h * MA_PER_A).astype(np.int64)")],
      ["tests/hardware/test_hw_safety.py"]),
    M("host_counts_covered_misses", "host aborts on missed deadlines the horizon covered",
      [(HW_ROBOT, "trip = mon.record_deadline(bool(late) and not covered)", "trip = mon.record_deadline(bool(late))")],
      ["tests/hardware/test_hw_run.py::test_late_host_is_covered_by_the_horizon"]),
    M("horizon_misses_touchdown", "horizon prediction rolls flight dynamics through a touch-down",
      [(HORIZON, "            if g0 > 0.0 and g1 <= 0.0:\n", "            if g0 > 0.0 and g1 <= 0.0 and False:\n")],
      ["tests/hardware/test_hw_horizon_run.py"]),
    M("device_horizon_count_misses_entry_1", "the device's horizon count leaves out ticks played from the first entry",
      [(DEVICE, "            if self._since <= h:\n                self.stats.horizon_ticks += 1",
        "            if 2 <= self._since <= h:\n                self.stats.horizon_ticks += 1")],
      ["tests/hardware/test_hw_run.py::test_late_host_is_covered_by_the_horizon"]),
    M("device_horizon_not_aligned", "firmware plays a late COMMAND from its main setpoint, not from its lag",
      [(DEVICE, "            self._since = lag\n", "            self._since = 0\n")],
      ["tests/hardware/test_hw_horizon_device.py"]),
    # --- the C reference firmware (docs/firmware.md); run as the C device of the same tests ------
    M("firmware_watchdog_double", "C firmware watchdog trips a watchdog period late",
      [(FIRMWARE, "uint32_t past = now - dev->deadline_us;", "uint32_t past = now - dev->deadline_us - watchdog_us(dev);")],
      ["tests/hardware/test_hw_device.py", CDEV]),
    M("firmware_leg_unclamped", "C firmware does not clamp the main leg setpoint to u_max",
      [(FIRMWARE, "dev->entries[0][0] = clamp_mA(dev, get_i16(p));", "dev->entries[0][0] = get_i16(p);")],
      ["tests/hardware/test_hw_device.py", CDEV]),
    M("firmware_stale_command_applied", "C firmware acts on duplicate and reordered COMMANDs",
      [(FIRMWARE, "if (d == 0 || d >= 65536 - 32) { s->reordered++; return SEQ_STALE; }",
        "if (d == 0 || d >= 65536 - 32) { s->reordered++; return SEQ_NEW; }")],
      ["tests/hardware/test_hw_device.py", CDEV]),
    M("firmware_horizon_not_aligned", "C firmware plays a late COMMAND from its main setpoint, not from its lag",
      [(FIRMWARE, "        dev->since = (uint8_t)lag;\n", "        dev->since = 0;\n")],
      ["tests/hardware/test_hw_horizon_cdevice.py", CDEV]),
    M("firmware_horizon_length_unchecked", "C decoder accepts a COMMAND whose horizon is cut short",
      [(FIRMWARE, "        return FRANK_V_MALFORMED; /* a horizon cut short is never used in part (§5) */",
        "        return FRANK_V_GOOD;")],
      [CDEV]),
    # --- precision on an imperfect robot (docs/robustness.md) ---------------------------------
    M("kalman_beta_factor", "steady-state Kalman velocity gain with 2 in place of 4",
      [(EST, "beta = 2.0 * (2.0 - alpha) - 4.0 * math.sqrt(1.0 - alpha)",
        "beta = 2.0 * (2.0 - alpha) - 2.0 * math.sqrt(1.0 - alpha)")], ["tests/control"]),
    M("rls_inverse_sign", "RLS target: the fitted offset added instead of removed",
      [(ADAPT, "t = self.origin + (command - self.origin - a) / b", "t = self.origin + (command - self.origin + a) / b")],
      ["tests/control", ROBUST]),
    M("integral_sign", "integral adaptation: correction grows with the overshoot",
      [(ADAPT, "c = self.correction + self.gain * (command - achieved)",
        "c = self.correction - self.gain * (command - achieved)")], ["tests/control", ROBUST]),
    M("speed_law_secant_sign", "model touch-down law steps the wrong way along its secant",
      [(HOP, "th2 = th1 - f1 / vslope", "th2 = th1 + f1 / vslope")], [ROBUST]),
    M("adapt_learns_clamped", "adaptation learns from a hop whose command was out of reach",
      [(PLANNERS, "if prev is not None and new_apex and not _clamped(prev):", "if prev is not None and new_apex:")],
      [ROBUST]),
    M("nelder_mead_expansion", "compiled Nelder-Mead expands by 1.5 instead of scipy's 2",
      [(STEPLEN, "xe[c] = 3.0 * xbar[c] - 2.0 * sim[2, c]", "xe[c] = 2.5 * xbar[c] - 1.5 * sim[2, c]")],
      ["tests/planning/test_step_length_compiled.py"]),
    M("step_plan_always_feasible", "a step-length plan that misses S_ref by more than S_TOL is called feasible",
      [(STEPLEN, "    feasible = miss <= S_TOL\n    return StepPlan(", "    feasible = True\n    return StepPlan(")],
      ["tests/planning/test_step_length.py", "tests/experiments/test_step_length.py"]),
    M("noise_fill_transposed", "the compiled noise fill draws the block column by column",
      [(PLANT, "    for i in range(out.shape[0]):\n        for j in range(out.shape[1]):\n            out[i, j]",
        "    for j in range(out.shape[1]):\n        for i in range(out.shape[0]):\n            out[i, j]")],
      ["tests/sim/test_noise_draws.py", "tests/sim/test_golden.py"]),
    M("apex_speed_cache_stale", "the model law is handed the apex speed of the apex plan's first thrust, not its last "
      "(a regression kill: only the golden snapshot sees it)",
      [(APEX, "        x0, f0, v0 = x1, f1, v1\n", "        x0, f0 = x1, f1\n")],
      ["tests/sim/test_golden.py"]),
    M("rls_cap_removed", "the RLS covariance is no longer capped at the prior",
      [(ADAPT, "        if trace > P_PRIOR_TRACE:\n", "        if False:\n")],
      ["tests/control", ROBUST]),
    M("grid_hold_for_other_thrust", "the grid reuses the stance held at one thrust start for another t_s",
      [(SLIP, "        if hold[HOLD_TS] != ts:\n", "        if hold[HOLD_TS] != hold[HOLD_TS]:\n")],
      ["tests/planning/test_slip.py", "tests/planning/test_reachable.py"]),
    M("grid_prefix_past_takeoff", "a policy taking off before its held state starts its leg angle from it",
      [(SLIP, "    if tau >= t0:\n        th, thd = slip_theta_from(ref, j0,",
        "    if True:\n        th, thd = slip_theta_from(ref, j0,")],
      ["tests/planning/test_slip.py", "tests/planning/test_reachable.py"]),
    M("sweep_batch_rows_shuffled", "a batch's rows are matched to the wrong points",
      [(SWEEPRUN, "for point, res in zip(points, rows):", "for point, res in zip(points, rows[::-1]):")],
      ["tests/sweep/test_run.py"]),
    M("adapt_wrong_hop", "adaptation pairs an apex with the next hop's command",
      [(PLANNERS, 'self.adapt.record("h", self.cfg.h_cmd(hop - 1), est[lay.E_APEX_Y], prev["h_plan"],',
        'self.adapt.record("h", self.cfg.h_cmd(hop), est[lay.E_APEX_Y], prev["h_plan"],')], [ROBUST]),
    # --- report figures (issue 13): what a reader of the figures would be misled by -----------
    M("fig6_first_hold", "Fig. 6 marks t_s at the first hold of L_lin instead of the one before the thrust",
      [(PAPER_FIGS, "    end = last_hold[-1]\n", "    end = last_hold[0]\n")], [FIGS_TEST]),
    M("fig4_error_panel_on_baseline", "Fig. 4 draws the L - L_ref panel for a run with no reference",
      [(PAPER_FIGS, "    if has_ref:\n        # PFL tracks", "    if True:\n        # PFL tracks")], [FIGS_TEST]),
    M("sat_share_fraction_in_table", "the page and terminal show sat_share as a fraction under a % header",
      [(TABLES, '"saturated share [%]", ".2f", 100.0, "_frac"', '"saturated share [%]", ".2f", 1.0, "_frac"')],
      [FIGS_TEST]),
    M("sweep_binned_median_few_points", "sweep figures draw a binned median through a dozen points",
      [(SWEEPFIG, "BINNED_MIN_POINTS = 40\n", "BINNED_MIN_POINTS = 10\n")], [FIGS_TEST]),
    M("link_horizon_entry_off_by_one", "the Link figure counts a missed tick as played from horizon entry j+1 "
      "(the tick since the answered TELEMETRY, not the entry after the main setpoint)",
      [(LINK_FIGS, "tick_us) - 1\n                covered[i] = 1 <= j <= h",
        "tick_us)\n                covered[i] = 1 <= j <= h")], ["tests/report/test_hardware_report.py"]),
    # --- user-facing rules (issue 13) ------------------------------------------------------------
    M("robot_file_after_overrides", "--robot/--set robot=FILE applied in command-line order, after robot.KEY",
      [(CONFIG_LOAD, "        if parts == [\"robot\"] and isinstance(value, str) and value:",
        "        if False:")], ["tests/cli/test_config_cli.py"]),
    M("arm_prompt_eof_is_no", "EOF at the arm prompt read as a plain 'no' (status: not confirmed)",
      [(HW_CLI, "    if not line:\n", "    if False:\n")], ["tests/cli/test_hardware_cli.py"]),
    M("port_opened_after_run_dir", "a bad port still creates a run directory",
      [(HW_RUN, "        raise PortError(port, e) from None", "        link = None")], ["tests/cli/test_hardware_cli.py"]),
    # --- trace writing (issue 15) --------------------------------------------------------------
    M("gformat_trusts_doubles_at_ties", "the compiled %.9g rounds near-ties with its own double arithmetic "
      "instead of handing them to Python's correctly rounded formatter",
      [(GFORMAT, "if abs(s - fl - 0.5) <= s * _BAND:", "if abs(s - fl - 0.5) < 0.0:")], [GFORMAT_TEST]),
    M("trace_writer_drops_rows_at_close", "the writer thread stops at close() without the rows still pending",
      [(RUNS, "                    if self._head == self._tail:\n                        if self._closing:",
        "                    if self._closing:\n                        if True:")], [WRITER_TEST]),
    # --- measurements that cannot flatter (issue 23): each module's figures against a plain recount ---
    M("summary_std_population", "summary.json's apex error std with ddof 0 (the population's) instead of 1",
      [(SUMMARY, "float(a.std(ddof=1))", "float(a.std(ddof=0))")], [METRICS_TEST]),
    M("summary_settled_from_hop2", "the settled apex figure starts one hop early",
      [(SUMMARY, "settled_apex = [s[\"apex_error_pct\"] for s in steps[SETTLED_APEX_HOP:]]",
        "settled_apex = [s[\"apex_error_pct\"] for s in steps[SETTLED_APEX_HOP - 1:]]")], [METRICS_TEST]),
    M("summary_nan_averaged", "a hop without an apex error (NaN) enters the mean",
      [(SUMMARY, "    a = np.array([v for v in values if v == v], dtype=float)\n    if a.size == 0:",
        "    a = np.array(values, dtype=float)\n    if a.size == 0:")], [METRICS_TEST]),
    M("summary_speed_error_signed", "the settled speed error averaged with its sign (errors cancel)",
      [(SUMMARY, 'xdot_err = [abs(s["xdot_error_pct"])', 'xdot_err = [(s["xdot_error_pct"])')], [METRICS_TEST]),
    M("loop_l_rms_not_per_tick", "steps.csv's L RMS divides the root, not the mean square, by the tick count",
      [(LOOP, "1e3 * math.sqrt(hs[pl.HS_ERR2] / n)", "1e3 * math.sqrt(hs[pl.HS_ERR2]) / n")], [METRICS_TEST]),
    M("loop_sat_share_off_by_one", "the saturated share divides by one tick more than the stance had",
      [(LOOP, "hs[pl.HS_N_SAT] / n if n", "hs[pl.HS_N_SAT] / (n + 1) if n")], [METRICS_TEST]),
    M("arrays_contact_delay_dropped", "sensors.contact_delay_ticks never reaches the simulated switch",
      [(ARRAYS, "    sc[pl.SC_DELAY + 5] = s.contact_delay_ticks\n", "")], [METRICS_TEST]),
    M("arrays_contact_debounce_dropped", "sensors.contact_debounce_ticks never reaches the simulated switch",
      [(ARRAYS, "    sc[pl.SC_DEBOUNCE] = s.contact_debounce_ticks\n", "")], [METRICS_TEST]),
    M("arrays_quantisation_variance", "a sensor's quantisation taken as variance step/12 instead of step^2/12",
      [(ARRAYS, "ch.resolution / math.sqrt(12.0)", "ch.resolution / 12.0")], ["tests/control/test_adaptation_estimation.py"]),
    M("arrays_estimate_theta_from_zero", "the estimate starts with the leg vertical, not at the measured angle",
      [(ARRAYS, "meas[lay.M_X], meas[lay.M_Y], meas[lay.M_TH], meas[lay.M_LA]",
        "meas[lay.M_X], meas[lay.M_Y], 0.0, meas[lay.M_LA]")], [METRICS_TEST]),
    M("arrays_ground_unclipped", "rough ground heights not clipped to ground.max_abs",
      [(ARRAYS, "np.clip(rng.normal(0.0, g.std, n), -g.max_abs, g.max_abs)", "rng.normal(0.0, g.std, n)")],
      [METRICS_TEST]),
    M("estimator_starts_from_plant", "the estimate starts from the plant's own initial state",
      [(LOOP, "    robot.reset(initial_flight_state(cfg))\n", "    Xf0 = initial_flight_state(cfg)\n    robot.reset(Xf0)\n"),
       (LOOP, "ctrl.start(measured_flight_state(cfg, first_sample()) if first_sample else initial_flight_state(cfg),",
        "ctrl.start(Xf0,")], [TRUTH_TEST]),
    M("baseline_learns_plant_truth", "the baseline learns from steps.csv's h_apex (the plant's truth)",
      [(PLANNERS, "            self.tuner.record(self.cfg.h_cmd(hop - 1) - est[lay.E_APEX_Y])\n", "            pass\n"),
       (PLANNERS, "    def on_apex(self, ctrl, hop: int, row: dict, plan: dict) -> None:\n        pass\n\n\ndef make_planner",
        "    def on_apex(self, ctrl, hop: int, row: dict, plan: dict) -> None:\n"
        "        self.tuner.record(row[\"h_cmd\"] - row[\"h_apex\"])\n\n\ndef make_planner")], [TRUTH_TEST]),
    M("estimator_told_plant_noise", "the estimator's noise model defaults to the plant's drawn noise",
      [(CONFIG, 'theta: float | None = Field(DATASHEET_MEAS_STD["theta"]', "theta: float | None = Field(None"),
       (CONFIG, 'L: float | None = Field(DATASHEET_MEAS_STD["L"]', "L: float | None = Field(None")],
      ["tests/sweep/test_spec.py::test_robustness_sweep_draws_plant_noise_the_estimator_is_not_told"]),
    M("spec_perturb_replaces_base", "a sweep's perturbation replaces the base config's plant mismatch",
      [(SPEC, "_round(f0 * (1.0 + d))", "_round(1.0 + d)")],
      ["tests/sweep/test_spec.py::test_random_draws_and_perturbations"]),
    M("uncertainty_dof_ignores_nuisance", "sysid's residual variance forgets the nuisance parameters' dof",
      [(UNCERT, "dof = max(1, n - p_total)", "dof = max(1, n - n_phys)")],
      ["tests/sysid/test_uncertainty.py::test_nuisance_columns_are_projected_out"]),
    M("uncertainty_inflation_formula", "sysid's AR(1) variance inflation 1/(1-rho) instead of (1+rho)/(1-rho)",
      [(UNCERT, "infl = (1.0 + rho) / (1.0 - rho)", "infl = 1.0 / (1.0 - rho)")],
      ["tests/sysid/test_uncertainty.py::test_autocorrelated_residuals_inflate_the_errors"]),
    M("protocol_offset_sign", "the wire's encoder offset added instead of removed",
      [(PROTOCOL, "return (counts - self.offset_counts) / self.counts_per_unit",
        "return (counts + self.offset_counts) / self.counts_per_unit")], ["tests/hardware/test_hw_protocol.py"]),
    M("protocol_mA_truncated", "currents truncated to the wire's mA instead of rounded",
      [(PROTOCOL, "round(current_A * MA_PER_A)", "int(current_A * MA_PER_A)")], ["tests/hardware/test_hw_protocol.py"]),
    M("rundir_cut_row_kept", "a report reads a trace's last, cut row as data",
      [(RUNDIR, 'truncated = bool(text) and not text.endswith("\\n")', "truncated = False")],
      ["tests/report/test_report.py::test_truncated_trace_drops_partial_row"]),
    M("contact_debounce_ignored", "the simulated contact switch reports its first read of a new state (no debounce)",
      [(PLANT, "for j in range(int(sc[SC_DEBOUNCE]) + 1):", "for j in range(1):")], ["tests/sim/test_sensors.py"]),
    M("baseline_thrust_while_compressing", "the Fig. 2 baseline thrusts while the leg compresses, not while it extends",
      [("frankctl/control/baseline.py", "    if Ld > 0.0:\n        u += thrust_A", "    if Ld < 0.0:\n        u += thrust_A")],
      ["tests/experiments/test_baseline.py"]),
    M("numba_cache_dir_too_late", "a process that imported numba before frankctl compiles into numba's "
      "per-file __pycache__ cache, where stale callee code can be found",
      [("frankctl/__init__.py", "\n_point_numba_at_the_cache()\n", "\n")],
      ["tests/sim/test_numba_cache_dir.py"]),
    # the MuJoCo plant (docs/mujoco.md)
    M("mjcf_main_spring_preload_sign", "the main spring's preload c_main with the wrong sign in the MJCF tendon",
      [("frankctl/sim/mjcf.py", 'springlength="{f(-p.c_main)}"', 'springlength="{f(p.c_main)}"')],
      ["tests/sim/test_mujoco_plant.py"]),
    M("mjcf_sea_armature_halved", "the SEA's reflected mass m_e halved in the MJCF",
      [("frankctl/sim/mjcf.py", 'armature="{f(p.m_e)}"', 'armature="{f(p.m_e / 2)}"')],
      ["tests/sim/test_mujoco_plant.py"]),
    M("mjcf_floor_priority_lost", "the floor's contact parameters averaged with the foot's MuJoCo defaults "
      "(a 20 ms contact whatever ground.stiffness says)",
      [("frankctl/sim/mjcf.py", ' priority="1"', '')],
      ["tests/sim/test_mujoco_plant.py"]),
    M("feedback_ramp_ignored", "the PFL error feedback acts in full from touch-down whatever feedback_ramp_s says",
      [("frankctl/control/pfl.py", "    if T <= 0.0 or tau >= T:\n        return 1.0", "    if True:\n        return 1.0")],
      ["tests/sim/test_mujoco_plant.py"]),
    M("touchdown_cap_reset", "a deferred touch-down resets its own tick count, so touchdown_max_ticks never ends it",
      [("frankctl/estimation.py", "        if not _foot_stopped(est, meas, L_prev, dt, crossed, Xs, cg, p):\n",
        "        if not _foot_stopped(est, meas, L_prev, dt, crossed, Xs, cg, p):\n            est[E_TD_N] = 0.0\n")],
      ["tests/estimation/test_touchdown_rules.py"]),
    M("foot_bounce_is_takeoff", "every contact loss is a take-off, a foot bounce with the leg compressed included",
      [("frankctl/estimation.py", "    if contact == FLIGHT and meas[M_L] < p[P_L0] - cg[CG_TO_TOL]:",
        "    if False:")],
      ["tests/sim/test_mujoco_plant.py"]),
    M("limits_pole_share", "the poles' bound at the sampling rate itself, not a tenth of it",
      [("frankctl/limits.py", "POLE_SHARE_OF_SAMPLING = 0.1", "POLE_SHARE_OF_SAMPLING = 1.0")],
      ["tests/test_limits.py"]),
    M("status_reserve_lost", "status.json written without its reserve: a full disk leaves it 'running'",
      [("frankctl/runs/rundir.py", 'self.write_json("status.json", obj, pad_to=STATUS_RESERVE)',
        'self.write_json("status.json", obj, pad_to=0)')],
      ["tests/runs/test_status_full_disk.py"]),
    M("settled_replan_on_touchdown_reading", "the settled re-plan plans on the touch-down's foot height again",
      [(PLANNERS, "        foot_y = est[lay.E_FOOTY_SETTLED]\n", "        foot_y = est[lay.E_FOOTY]\n")],
      ["tests/control/test_settled_replan.py"]),
    M("settled_replan_new_noise_block", "the simulator draws a fresh noise block after the host's settled-foot "
      "re-plan, which no device sees: lockstep no longer replays simulate's noise",
      [(SIM_ROBOT, "                self._noise_row = row0 + rows\n", "                self._noise_row = 0\n")],
      ["tests/hardware/test_hw_run.py::test_lockstep_replays_the_simulators_sensor_noise"]),
    M("touchdown_speed_term_unused", "the touch-down speed fit learns c but the target ignores it",
      [(ADAPT, "        t = self.origin + (command - self.origin - a - c * self._z(z)) / b\n",
        "        t = self.origin + (command - self.origin - a - 0.0 * c * self._z(z)) / b\n")],
      ["tests/control/test_adaptation_estimation.py"]),
    M("step_touchdown_speed_unwired", "step-length runs build their step channel without the touch-down speed term",
      [(PLANNERS, '                                                 ("S",) if a.touchdown_speed else ()))\n',
        '                                                 ()))\n')],
      ["tests/experiments/test_step_length.py::test_the_step_fit_on_the_touchdown_speed_is_wired"]),
    M("step_touchdown_speed_not_passed", "the step channel learns without the leg speed of the plan's touch-down",
      [(PLANNERS, 'prev["S_plan"], prev.get("ld_td", math.nan))\n', 'prev["S_plan"], math.nan)\n')],
      ["tests/experiments/test_step_length.py::test_the_step_fit_on_the_touchdown_speed_is_wired"]),
    M("geometric_flight_ignores_landing_height", "the boom-as-it-is flight of the step planner lands on the take-off's ground, not the planned foothold's",
      [("frankctl/planning/reachable.py", "    Xtd, t, ok = predict_flight(Xf, theta_next, cg[CG_LA_FLIGHT], foot_y + cg[CG_LAND_DY], STOP_TOUCHDOWN,\n",
        "    Xtd, t, ok = predict_flight(Xf, theta_next, cg[CG_LA_FLIGHT], foot_y, STOP_TOUCHDOWN,\n")],
      ["tests/model/test_boom_geometric.py::test_geometric_flight_lands_on_the_planned_foothold_height"]),
    M("no_answer_before_resend", "a host woken past its no-answer guard gives up without asking the device again",
      [(HW_ROBOT, "            dead_at = max(self._last_rx + self.no_answer_s, self._last_tx + self.resend_after_s)\n",
        "            dead_at = self._last_rx + self.no_answer_s\n")],
      ["tests/hardware/test_hw_run.py::test_a_host_descheduled_past_the_no_answer_guard_asks_again_before_giving_up"]),
    M("compliant_friction_unclipped", "the compliant ground's tangential force is not clipped to mu*F_n: the foot never slips",
      [(COMPLIANT, "    if ft > lim:\n        ft = lim\n    elif ft < -lim:\n        ft = -lim\n", "")],
      ["tests/sim/test_compliant_ground.py"]),
    M("compliant_ground_pulls", "the compliant ground's damping may pull the foot down (no F_n >= 0 clip)",
      [(COMPLIANT, "    if fn <= 0.0:\n        return 0.0, 0.0\n    a = anchor", "    a = anchor")],
      ["tests/sim/test_compliant_ground.py"]),
    M("lookahead_ignores_next_step", "the look-ahead scores every candidate as safe: horizon 2 is the paper's rule",
      [(LOOKAHEAD, "    m1 = _margin(grid, S1)\n", "    m1 = math.inf\n")],
      ["tests/terrain/test_lookahead.py"]),
    M("pick_stones_out_of_range_free", "the foothold rule no longer weighs a step outside the step range",
      [(TERRAIN, "            c = cost[j] + (d - step_m) ** 2 + OUT_OF_RANGE_WEIGHT * out ** 2\n",
        "            c = cost[j] + (d - step_m) ** 2\n")],
      ["tests/terrain/test_lookahead.py"]),
    M("pick_stones_one_step_back", "the foothold rule only looks one stone back: it can never skip a stone",
      [(TERRAIN, "        while j >= 0 and (j == i - 1 or xs[i] - xs[j] <= 2.0 * hi):\n",
        "        while j >= 0 and j == i - 1:\n")],
      ["tests/terrain/test_lookahead.py"]),
]


# ------------------------------------------------------------------------------------------

IGNORE = shutil.ignore_patterns(".git", ".venv", "results", "__pycache__", ".pytest_cache", "*.egg-info",
                                "node_modules", "build")


@dataclass
class Outcome:
    name: str
    status: str          # killed, survived, error
    by: str = ""
    seconds: float = 0.0
    detail: str = field(default="", repr=False)


def apply_edits(root: Path, m: Mutant) -> None:
    for rel, old, new in m.edits:
        path = root / rel
        text = path.read_text()
        n = text.count(old)
        if n != 1:
            raise LookupError(f"{m.name}: {rel}: the text to mutate occurs {n} times (expected once): {old!r}")
        path.write_text(text.replace(old, new))


def check_edits(m: Mutant) -> None:
    """The edits apply to the tree as it is now (without touching it)."""
    for rel, old, _ in m.edits:
        n = (ROOT / rel).read_text().count(old)
        if n != 1:
            raise LookupError(f"{m.name}: {rel}: the text to mutate occurs {n} times (expected once): {old!r}")


def slot_env(slot: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(slot / "repo")
    env["XDG_CACHE_HOME"] = str(slot / "cache")  # frankctl keys the numba cache dir on the sources
    env.pop("NUMBA_CACHE_DIR", None)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def fresh_copy(slot: Path) -> Path:
    repo = slot / "repo"
    if repo.exists():
        shutil.rmtree(repo)
    shutil.copytree(ROOT, repo, ignore=IGNORE)  # copy2 keeps mtimes, so numba's index stays valid
    return repo


def assert_imports_copy(slot: Path) -> None:
    """The copy's frankctl is the one imported, not the editable install's."""
    env = slot_env(slot)
    out = subprocess.run([sys.executable, "-c", "import frankctl, os; print(os.environ['NUMBA_CACHE_DIR']);"
                          "print(frankctl.__file__)"], cwd=slot / "repo", env=env,
                         capture_output=True, text=True, check=True).stdout.split()
    cache, mod = Path(out[0]), Path(out[1])
    if slot / "repo" not in mod.parents or slot / "cache" not in cache.parents:
        raise RuntimeError(f"the copy is not what gets imported: frankctl from {mod}, numba cache {cache}")


def run_tests(slot: Path, tests: list[str], timeout: float) -> tuple[int, str, float]:
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-m", "not slow", "-p", "no:cacheprovider",
           "--import-mode=importlib", "-o", "addopts=", "--tb=line", "-rfE", *tests]
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, cwd=slot / "repo", env=slot_env(slot), capture_output=True, text=True,
                           timeout=timeout)
        return p.returncode, p.stdout + p.stderr, time.perf_counter() - t0
    except subprocess.TimeoutExpired as e:
        return TIMEOUT, f"timeout after {timeout:.0f} s\n{e.stdout or ''}", time.perf_counter() - t0


TIMEOUT = -9


def failed_tests(output: str) -> list[str]:
    """Node ids of the tests pytest reported FAILED or ERROR (-rfE summary lines)."""
    out = []
    for line in output.splitlines():
        if line.startswith(("FAILED ", "ERROR ")):
            out.append(line.split()[1].split(" - ")[0])
    return out


def named_by(node: str, tests: tuple[str, ...]) -> bool:
    """Whether a failing node id is one of the named tests (a file, a folder or a node id)."""
    path = node.split("::")[0]
    for t in tests:
        if node == t or node.startswith(t + "::") or node.startswith(t + "[") or path == t:
            return True
        if "::" not in t and path.startswith(t.rstrip("/") + "/"):
            return True
    return False


def named_tests(mutants: list[Mutant]) -> list[str]:
    """Every test the mutants name, once each, in order of first mention."""
    seen: list[str] = []
    for m in mutants:
        for t in m.tests:
            if t not in seen and (ROOT / t.split("::")[0]).exists():
                seen.append(t)
    # a node id inside a named file or folder already runs with it
    return [t for t in seen if not any(o != t and named_by(t, (o,)) for o in seen)]


def verdict(m: Mutant, rc: int, out: str) -> tuple[str, str]:
    """(status, by) of a mutant from its tests' exit code and output."""
    if rc == 0:
        return "survived", ""
    if rc == TIMEOUT:
        return "error", "timeout"
    failed = failed_tests(out)
    if rc != 1:  # 2: collection error or interrupted, 3-5: internal error, usage, nothing collected
        return "error", f"pytest exit {rc}" + (f": {failed[0]}" if failed else "")
    mine = [f for f in failed if named_by(f, m.tests)]
    if mine:
        return "killed", mine[0]
    return "error", f"failed outside the named tests: {failed[0]}" if failed else "pytest exit 1, no failure listed"


def run_mutant(m: Mutant, slot: Path, timeout: float, fresh_cache: bool) -> Outcome:
    t0 = time.perf_counter()
    if not m.tests:
        return Outcome(m.name, "error", "names no tests", 0.0)
    if fresh_cache and (slot / "cache").exists():
        shutil.rmtree(slot / "cache")
    repo = fresh_copy(slot)
    try:
        apply_edits(repo, m)
    except LookupError as e:
        return Outcome(m.name, "error", str(e), time.perf_counter() - t0)
    if m.post:
        p = subprocess.run(list(m.post), cwd=repo, env=slot_env(slot), capture_output=True, text=True)
        if p.returncode != 0:
            return Outcome(m.name, "error", f"post step failed: {p.stderr[-300:]}", time.perf_counter() - t0)
    tests = named_tests([m])
    if not tests:  # pytest with no paths would run the whole suite
        return Outcome(m.name, "error", "none of its named tests exists", time.perf_counter() - t0)
    rc, out, _ = run_tests(slot, tests, timeout)
    status, by = verdict(m, rc, out)
    return Outcome(m.name, status, by, time.perf_counter() - t0, out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", nargs="*", default=None, help="mutant names to run")
    ap.add_argument("--list", action="store_true", help="list the mutants and check their edits apply")
    ap.add_argument("--timeout", type=float, default=900.0, help="per mutant [s]")
    ap.add_argument("--fresh-cache", action="store_true", help="compile every mutant from scratch")
    ap.add_argument("--workdir", type=Path, default=Path(tempfile.gettempdir()) / "frankctl-mutants")
    ap.add_argument("--verbose", action="store_true", help="print the test output of survivors and errors")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run of the tests")
    args = ap.parse_args(argv)

    mutants = [m for m in MUTANTS if args.only is None or m.name in args.only]
    if args.only and len(mutants) != len(args.only):
        ap.error(f"unknown mutants: {sorted(set(args.only) - {m.name for m in MUTANTS})}")
    stale = []
    for m in mutants:
        try:
            check_edits(m)
        except LookupError as e:
            stale.append(str(e))
    if stale:
        print("mutants whose text no longer matches the code (update MUTANTS):", file=sys.stderr)
        for s in stale:
            print("  " + s, file=sys.stderr)
        return 2
    if args.list:
        for m in mutants:
            print(f"{m.name:32s} {m.why}")
        return 0

    slots = [args.workdir / f"slot{i}" for i in range(max(1, args.jobs))]
    for s in slots:
        s.mkdir(parents=True, exist_ok=True)
        fresh_copy(s)
        assert_imports_copy(s)

    if not args.no_baseline:
        # A test that fails without any mutation would "kill" every mutant naming it: every
        # named test must pass on the unmutated copy first (this also fills slot 0's numba cache).
        tests = named_tests(mutants)
        if not tests:
            print("none of the selected mutants' named tests exists", file=sys.stderr)
            return 2
        rc, out, dt = run_tests(slots[0], tests, args.timeout)
        state = "passed" if rc == 0 else "TIMED OUT" if rc == TIMEOUT else "FAILED"
        print(f"baseline (no mutation, {len(tests)} named test paths): {state} in {dt:.0f} s", flush=True)
        if rc != 0:
            print(out[-3000:], file=sys.stderr)
            return 2

    free = list(slots)
    import threading
    lock = threading.Lock()

    def job(m: Mutant) -> Outcome:
        with lock:
            slot = free.pop()
        try:
            o = run_mutant(m, slot, args.timeout, args.fresh_cache)
        finally:
            with lock:
                free.append(slot)
        print(f"  {o.name:32s} {o.status:8s} {o.seconds:6.1f} s  {o.by}", flush=True)
        return o

    t0 = time.perf_counter()
    print(f"{len(mutants)} mutants, {len(slots)} at a time, each against its named tests", flush=True)
    with ThreadPoolExecutor(len(slots)) as ex:
        outcomes = list(ex.map(job, mutants))
    total = time.perf_counter() - t0

    w = max(len(o.name) for o in outcomes)
    print()
    print(f"| {'mutant':{w}s} | result   | killed by | s |")
    print(f"|{'-' * (w + 2)}|----------|-----------|---|")
    for o in outcomes:
        print(f"| {o.name:{w}s} | {o.status:8s} | {o.by} | {o.seconds:.0f} |")
    killed = sum(o.status == "killed" for o in outcomes)
    print(f"\n{killed}/{len(outcomes)} killed in {total:.0f} s wall ({args.jobs} jobs)")
    bad = [o for o in outcomes if o.status != "killed"]
    if args.verbose:
        for o in bad:
            print(f"\n===== {o.name} ({o.status})\n{o.detail[-3000:]}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""Synthetic run directories that follow docs/run-format.md column for column.

The motion is kinematically consistent rather than simulated: ballistic flights between apexes,
a stance with the foot pinned and L(t) = L0 − A·sin(πτ/T_s), the leg angle sweeping from θ_TD
to θ_TO. That keeps every figure's input realistic (stance ~0.2 s, hip ~0.6 m, 1 kHz ticks)
without depending on the simulator being written alongside.
"""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from frankctl.report import make_report

L0 = 0.543
G = 9.81
DT = 0.001  # controller tick [s]
U_MAX = 15.0  # current limit [A]
T_STANCE = 0.2  # [s]
THETA_TD, THETA_TO = -0.06, 0.06  # [rad]
XD = 0.4  # forward speed in flight [m/s]
LA_SPEED = 0.5  # actuator profile slope [m/s]

STEP_COLUMNS = [
    "step", "h_cmd", "h_apex", "apex_error_pct", "theta_td_cmd", "theta_td", "theta_to",
    "xdot_apex", "foot_x", "ground_y", "step_length", "ld_to_des", "ld_to_actual", "u_peak",
    "sat_share", "L_rms_mm", "grf_min", "slip", "t_td", "t_to", "t_apex", "plan_ms", "replan_ms",
]
STEP_LENGTH_COLUMNS = [
    "step_length_cmd", "step_length_pred", "step_length_error", "feasible", "infeasible_dist",
    "grid_ms", "refine_ms",
]
TRACE_COLUMNS = [
    "t", "step", "phase", "x", "y", "theta", "L", "La", "xd", "yd", "thetad", "Ld", "Lad",
    "u_leg", "u_hip", "L_ref", "Ld_ref", "Ldd_ref", "Lddd_ref", "La_ref", "Ldd", "Lddd",
    "grf_n", "grf_t", "m_theta", "m_L", "m_La", "m_x", "m_y", "m_contact",
]
H_CMD = [0.62, 0.64, 0.66, 0.63, 0.61, 0.65, 0.62, 0.64]


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    v = float(v)
    return "nan" if math.isnan(v) else repr(v)


def _write_csv(path: Path, columns: list[str], rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for row in rows:
            w.writerow([_fmt(row[c]) for c in columns])


def _la_profile(tau: np.ndarray, la0: float = 0.03, t_s: float = 0.118) -> np.ndarray:
    """Paper eq. 8 style: up to L_a0 at full speed, hold, then full speed from t_s."""
    rise = np.minimum(LA_SPEED * tau, la0)
    return np.where(tau < t_s, rise, la0 + LA_SPEED * (tau - t_s))


def write_run(
    root: Path,
    name: str = "run_a",
    *,
    kind: str = "apex_height",
    controller: str = "pfl",
    hops: int = 6,
    seed: int = 0,
    apex_noise_m: float = 0.002,
    config_changes: dict[str, Any] | None = None,
    status: str = "completed",
    ground: list[float] | None = None,
) -> Path:
    rng = np.random.default_rng(seed)
    run = root / name
    run.mkdir(parents=True)
    ground = ground or [0.0] * hops
    step_length = kind == "step_length"

    # Event times and hop geometry, hop by hop.
    h_prev, t, x = 0.62, 0.0, 0.0
    events = []
    for i in range(hops):
        gy = ground[i]
        y_td = gy + L0 * math.cos(THETA_TD)
        t_td = t + math.sqrt(2 * (h_prev - y_td) / G)
        x_td = x + XD * (t_td - t)
        foot_x = x_td - L0 * math.sin(THETA_TD)
        t_to = t_td + T_STANCE
        x_to = foot_x + L0 * math.sin(THETA_TO)
        y_to = gy + L0 * math.cos(THETA_TO)
        h_cmd = H_CMD[i % len(H_CMD)]
        h_apex = h_cmd + float(rng.normal(0, apex_noise_m))
        vy_to = math.sqrt(2 * G * (h_apex - y_to))
        t_apex = t_to + vy_to / G
        events.append(dict(i=i, t0=t, h0=h_prev, x0=x, t_td=t_td, foot_x=foot_x, gy=gy, t_to=t_to,
                           x_to=x_to, y_to=y_to, vy_to=vy_to, t_apex=t_apex, h_cmd=h_cmd,
                           h_apex=h_apex))
        h_prev, t, x = h_apex, t_apex, x_to + XD * (t_apex - t_to)

    n_ticks = int(events[-1]["t_apex"] / DT)
    ts = np.arange(n_ticks) * DT
    tr = {c: np.full(n_ticks, np.nan) for c in TRACE_COLUMNS}
    tr["t"] = ts
    tr["phase"] = np.zeros(n_ticks)
    la_state = 0.0
    for ev in events:
        seg = (ts > ev["t0"]) & (ts <= ev["t_apex"]) if ev["i"] else (ts <= ev["t_apex"])
        idx = np.flatnonzero(seg)
        tt = ts[idx]
        tr["step"][idx] = ev["i"]
        down = tt < ev["t_td"]
        stance = (tt >= ev["t_td"]) & (tt < ev["t_to"])
        up = tt >= ev["t_to"]
        # Flight down from the previous apex, flight up to this apex: ballistic hip.
        tr["x"][idx[down]] = ev["x0"] + XD * (tt[down] - ev["t0"])
        tr["y"][idx[down]] = ev["h0"] - 0.5 * G * (tt[down] - ev["t0"]) ** 2
        tr["theta"][idx[down]] = THETA_TD
        dtu = tt[up] - ev["t_to"]
        tr["x"][idx[up]] = ev["x_to"] + XD * dtu
        tr["y"][idx[up]] = ev["y_to"] + ev["vy_to"] * dtu - 0.5 * G * dtu**2
        tr["theta"][idx[up]] = THETA_TO + (THETA_TD - THETA_TO) * np.minimum(dtu / 0.15, 1.0)
        # Stance: foot pinned, L = L0 - a(τ)·sin(wτ) with a(τ) blending so that L̇ matches the
        # ballistic vertical speeds at touch-down and take-off.
        tau = tt[stance] - ev["t_td"]
        w = math.pi / T_STANCE
        vy_td = math.sqrt(2 * G * (ev["h0"] - (ev["gy"] + L0 * math.cos(THETA_TD))))
        a_td, a_to = vy_td / (w * math.cos(THETA_TD)), ev["vy_to"] / (w * math.cos(THETA_TO))
        da = (a_to - a_td) / T_STANCE
        s_idx = idx[stance]

        def leg(scale):
            a = scale * (a_td + da * tau)
            d = scale * da
            sn, cs = np.sin(w * tau), np.cos(w * tau)
            return (L0 - a * sn, -(d * sn + a * w * cs), -(2 * d * w * cs - a * w**2 * sn),
                    3 * d * w**2 * sn + a * w**3 * cs)

        L, Ld, Ldd, Lddd = leg(1.0)
        th = THETA_TD + (THETA_TO - THETA_TD) * tau / T_STANCE
        tr["phase"][s_idx] = 1
        tr["L"][s_idx] = L
        tr["theta"][s_idx] = th
        tr["x"][s_idx] = ev["foot_x"] + L * np.sin(th)
        tr["y"][s_idx] = ev["gy"] + L * np.cos(th)
        tr["Ld"][s_idx] = Ld
        (tr["L_ref"][s_idx], tr["Ld_ref"][s_idx], tr["Ldd_ref"][s_idx],
         tr["Lddd_ref"][s_idx]) = leg(1.02)
        tr["Ldd"][s_idx] = Ldd + rng.normal(0, 0.1, tau.size)
        tr["Lddd"][s_idx] = Lddd
        tr["La_ref"][s_idx] = _la_profile(tau)
        # The drive spikes after touch-down and at the t_s switch: some ticks hit the limit.
        u = 15.5 * np.sin(2 * w * tau + 0.3) + 1.0
        tr["u_leg"][s_idx] = np.clip(u, -U_MAX, U_MAX)
        tr["u_hip"][s_idx] = 0.0
        tr["grf_n"][s_idx] = 2389.0 * (L0 - L) + 30.0
        tr["grf_t"][s_idx] = 5.0 * np.sin(w * tau)
        # Flight velocities are the ballistic ones, not finite differences across the impacts.
        tr["yd"][idx[down]] = -G * (tt[down] - ev["t0"])
        tr["yd"][idx[up]] = ev["vy_to"] - G * dtu
    flight = tr["phase"] == 0
    tr["L"][flight] = L0
    tr["Ld"][flight] = 0.0
    tr["u_hip"][flight] = 2.0 * np.sin(ts[flight] * 7.0)
    tr["grf_n"][flight] = 0.0
    tr["grf_t"][flight] = 0.0
    # The SEA lags its profile (first-order, 20 ms) and relaxes to 0 in flight.
    la = np.empty(n_ticks)
    for k in range(n_ticks):
        target = tr["La_ref"][k] if tr["phase"][k] == 1 else 0.0
        la_state += (target - la_state) * DT / 0.02
        la[k] = la_state
    tr["La"] = la
    tr["u_leg"][flight] = -60.0 * la[flight]
    yd_flight = tr["yd"].copy()
    for src, dst in (("x", "xd"), ("y", "yd"), ("theta", "thetad"), ("La", "Lad")):
        tr[dst] = np.gradient(tr[src], DT)
    tr["yd"][flight] = yd_flight[flight]
    # Sensor samples: encoder quantisation plus a little noise on the boom-derived hip position.
    tr["m_theta"] = np.round(tr["theta"] / 1e-4) * 1e-4
    tr["m_L"] = np.round(tr["L"] / 2e-5) * 2e-5
    tr["m_La"] = np.round(tr["La"] / 2e-5) * 2e-5
    tr["m_x"] = tr["x"] + rng.normal(0, 5e-4, n_ticks)
    tr["m_y"] = tr["y"] + rng.normal(0, 5e-4, n_ticks)
    tr["m_contact"] = tr["phase"]

    steps = []
    prev_foot = math.nan
    for ev in events:
        i = ev["i"]
        rows = np.flatnonzero((tr["step"] == i) & (tr["phase"] == 1))
        u = np.abs(tr["u_leg"][rows])
        err = tr["L"][rows] - tr["L_ref"][rows]
        row = dict(
            step=i, h_cmd=ev["h_cmd"], h_apex=ev["h_apex"],
            apex_error_pct=100 * abs(ev["h_apex"] - ev["h_cmd"]) / (ev["h_cmd"] - L0 - ev["gy"]),
            theta_td_cmd=THETA_TD, theta_td=THETA_TD + float(rng.normal(0, 0.002)),
            theta_to=THETA_TO, xdot_apex=XD + float(rng.normal(0, 0.01)), foot_x=ev["foot_x"],
            ground_y=ev["gy"], step_length=ev["foot_x"] - prev_foot, ld_to_des=1.2,
            ld_to_actual=1.2 + float(rng.normal(0, 0.02)), u_peak=float(u.max()),
            sat_share=float(np.mean(u >= U_MAX)), L_rms_mm=1000 * float(np.sqrt(np.mean(err**2))),
            grf_min=float(tr["grf_n"][rows].min()), slip=0, t_td=ev["t_td"], t_to=ev["t_to"],
            t_apex=ev["t_apex"], plan_ms=math.nan if i == 0 else float(rng.uniform(2, 9)),
            replan_ms=float(rng.uniform(0.5, 2)),
        )
        if step_length:
            cmd = 0.17 if (i // 3) % 2 == 0 else 0.18
            feasible = i != 4
            row.update(
                step_length_cmd=cmd, step_length_pred=cmd + float(rng.normal(0, 0.003)),
                step_length_error=row["step_length"] - cmd, feasible=feasible,
                infeasible_dist=0.0 if feasible else 0.02, grid_ms=float(rng.uniform(5, 9)),
                refine_ms=float(rng.uniform(1, 3)),
            )
        steps.append(row)
        prev_foot = ev["foot_x"]

    _write_csv(run / "steps.csv", STEP_COLUMNS + (STEP_LENGTH_COLUMNS if step_length else []),
               steps)
    trace_rows = [{c: tr[c][k] for c in TRACE_COLUMNS} for k in range(n_ticks)]
    _write_csv(run / "trace.csv", TRACE_COLUMNS, trace_rows)

    config = {
        "kind": kind,
        "seed": seed,
        "robot": {"L0": L0, "m_s": 7.59, "k": 2389.0, "u_max": U_MAX, "g": G},
        "controller": {"kind": controller, "variant": "full",
                       "gains": {"omega_n": 60.0, "zeta": 1.0, "p3": 150.0, "p4": 150.0}},
        "experiment": {"hops": hops, "h_cmd": H_CMD[:hops], "xdot_r": 0.42},
        "sim": {"dt": 2e-4, "controller_rate_hz": 1000},
    }
    for dotted, value in (config_changes or {}).items():
        node = config
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    (run / "overrides.yaml").write_text(yaml.safe_dump([f"{k}={v}" for k, v in (config_changes or {}).items()]))
    metadata = dict(
        seed=seed, command=f"frankctl simulate configs/{kind}.yaml", argv=["frankctl", "simulate"],
        frankctl_version="0.1.0", git_commit="0" * 40, git_dirty=False, python="3.11.7",
        numpy=np.__version__, scipy="1.17.1", numba="0.68.1", started_utc="2026-01-01T00:00:00Z",
        kind=kind, params_hash="abc123", plant_params_hash="abc123",
    )
    (run / "metadata.json").write_text(json.dumps(metadata, indent=1))
    (run / "status.json").write_text(json.dumps({"status": status, "reason": "", "hops": hops}))
    # summary.json as the simulator writes it (experiments/summary.py): sample std, a plain
    # mean of the per-step saturated shares.
    err = np.array([s["apex_error_pct"] for s in steps])
    plan = np.array([s["plan_ms"] for s in steps])
    summary = dict(
        kind=kind, hops=hops, status=status, reason="", apex_error_pct_mean=float(err.mean()),
        apex_error_pct_std=float(err.std(ddof=1)), apex_error_pct_max=float(err.max()),
        L_rms_mm_mean=float(np.mean([s["L_rms_mm"] for s in steps])),
        u_peak_max=float(max(s["u_peak"] for s in steps)),
        sat_share=float(np.mean([s["sat_share"] for s in steps])),
        plan_ms_p50=float(np.nanpercentile(plan, 50)), plan_ms_p99=float(np.nanpercentile(plan, 99)),
        sim_time_s=float(ts[-1]), wall_s=1.0, realtime_factor=float(ts[-1]),
    )
    if step_length:
        sl = np.array([s["step_length_error"] for s in steps if s["feasible"]])
        sl = sl[np.isfinite(sl)]
        summary.update(step_length_error_mean=float(sl.mean()),
                       step_length_error_std=float(sl.std(ddof=1)))
    (run / "summary.json").write_text(json.dumps(summary, indent=1))
    return run


@pytest.fixture
def make_run(tmp_path):
    def factory(name: str = "run_a", **kw) -> Path:
        return write_run(tmp_path / "results", name, **kw)

    return factory


@pytest.fixture(scope="session")
def session_runs(tmp_path_factory):
    """Runs shared by the read-only tests, so the expensive reports are made once."""
    root = tmp_path_factory.mktemp("results")
    return {
        "pfl": write_run(root, "20260101T000000Z_apex_height_s0", seed=0),
        "baseline": write_run(root, "20260101T000100Z_apex_height_baseline_s0", seed=1,
                              controller="baseline", apex_noise_m=0.01,
                              config_changes={"controller.gains": None,
                                              "controller.pi": {"k_p": 0.5, "k_i": 0.1}}),
        "step_length": write_run(root, "20260101T000200Z_step_length_s0", seed=2,
                                 kind="step_length", hops=7),
    }


# --- shared reports (made once: figures are the slow part) ---------------------------------


@pytest.fixture(scope="session")
def single_report(session_runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("single") / "report"
    return make_report([session_runs["pfl"]], out, animate=True)


@pytest.fixture(scope="session")
def compare_report(session_runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare") / "report"
    return make_report([session_runs["pfl"], session_runs["baseline"]], out, animate=True)


@pytest.fixture(scope="session")
def step_length_report(session_runs, tmp_path_factory):
    out = tmp_path_factory.mktemp("step_length") / "report"
    return make_report([session_runs["step_length"]], out, hops=[2, 3], animate=True)


# --- headless Chromium ----------------------------------------------------------------------


def _find_chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


@pytest.fixture(scope="session")
def chromium() -> str:
    """Headless Chromium, installed beforehand by `make browser` (.ci/run does that).

    A test never installs anything on the host. Without the browser the page check is skipped
    on a developer's machine, and fails under CI=true, where a skip would pass a check that
    never ran.
    """
    found = _find_chromium()
    if found:
        return found
    msg = "headless Chromium is not installed: run `make browser` (Debian's 'chromium' package)"
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(msg + " (CI=true: the page check must run)")
    pytest.skip(msg)

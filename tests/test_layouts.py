"""The array and column layouts are declared once (frankctl/layout_spec.py, issue 24): the
generated constants and docs are current, the slots of a layout are disjoint and contiguous,
every slot has a unit and a meaning, and the rows are filled by name."""
from __future__ import annotations

import importlib
import math

import numpy as np
import pytest

from frankctl import layout_spec as spec
from frankctl.layout_spec import LAYOUTS, ROOT


def _module(lay: spec.Layout):
    return importlib.import_module(lay.module.removesuffix(".py").replace("/", "."))


def test_generated_blocks_and_docs_are_current():
    stale = [str(p.relative_to(ROOT)) for p, text in spec.generated_files().items()
             if not p.exists() or p.read_text() != text]
    assert not stale, f"run `python -m frankctl.layout_spec`: stale {stale}"


@pytest.mark.parametrize("lay", LAYOUTS, ids=lambda lay: lay.key)
def test_slots_are_disjoint_contiguous_and_documented(lay):
    names = [s.name for s in lay.slots]
    assert len(set(names)) == len(names), f"{lay.key}: a name twice"
    covered: list[int] = []
    for slot, i in lay.offsets():
        assert slot.width >= 1, f"{lay.key}.{slot.name}: width {slot.width}"
        assert slot.unit.strip() and slot.meaning.strip(), f"{lay.key}.{slot.name} needs a unit and a meaning"
        covered += range(i, i + slot.width)
    # every index from the start to the length exactly once: no overlap, no gap
    assert covered == list(range(lay.start, lay.length))
    assert lay.title and lay.module


def test_constant_names_are_unique_across_layouts():
    """One name, one slot: the plant's per-hop record and slip's stance hold were both HS_*."""
    seen: dict[str, str] = {}
    for lay in LAYOUTS:
        if lay.kind != "array":
            continue
        for name in [lay.const(s) for s in lay.slots] + [lay.length_const]:
            if lay.key == "ref_pending" and name == "R_LEN":
                continue
            assert name not in seen, f"{name} in both {seen[name]} and {lay.key}"
            seen[name] = lay.key
    columns = [s.name for lay in LAYOUTS if lay.kind == "columns" for s in lay.slots]
    assert len(set(columns)) == len(columns), "a steps.csv column in two tables"


@pytest.mark.parametrize("lay", LAYOUTS, ids=lambda lay: lay.key)
def test_the_module_holds_the_table(lay):
    mod = _module(lay)
    if lay.kind == "array":
        for slot, i in lay.offsets():
            assert getattr(mod, lay.const(slot)) == i, lay.const(slot)
        assert getattr(mod, lay.length_const) == lay.length
    if lay.names:
        assert getattr(mod, lay.names) == tuple(s.name for s in lay.slots)
    for name, value, _ in lay.sizes:
        assert getattr(mod, name) == value


def test_nested_widths_follow_their_layouts():
    from frankctl.control import reference as ref
    from frankctl.planning import slip
    from frankctl.sim import plant as pl

    widths = {(lay.key, s.name): s.width for lay in LAYOUTS for s in lay.slots}
    assert widths["pf", "REF"] == ref.R_LEN and widths["ref_pending", "PEND0"] == ref.R_LEN
    assert spec.R_PENDING.start == ref.R_LEN
    assert widths["ref", "SEG0"] == ref.SEG_W * ref.MAX_SEG
    assert spec.MAX_NODES == slip.MAX_NODES and widths["wk", "ROT"] == 2 * slip.MAX_NODES
    assert all(widths["sc", n] == pl.N_CH for n in ("NOISE", "RES", "DELAY"))


def test_parameter_units_agree_with_robot_params():
    from frankctl.params import _UNITS, RobotParams

    for slot in spec.P.slots:
        if slot.name in _UNITS:
            assert _UNITS[slot.name] == ("" if slot.unit == "-" else slot.unit), slot.name
            field = RobotParams.model_fields[slot.name]
            assert f"[{slot.unit}]" in (field.description or ""), slot.name
    assert set(RobotParams().to_array().shape) == {len(spec.P.slots)}


def test_trace_row_fills_every_column_by_name():
    from frankctl import layout as lay
    from frankctl.sim import plant as pl

    state = dict(t=0.5, step=7, phase=1.0, x=0.1, y=0.9, theta=-0.05, L=0.5, La=0.02, xd=0.4, yd=-0.3,
                 thetad=1.5, Ld=-0.7, Lad=0.2, u_leg=3.0, u_hip=-1.0, grf_n=150.0, grf_t=-4.0)
    cout = np.zeros(lay.C_LEN)
    from_cout = {"L_ref": lay.C_LREF, "Ld_ref": lay.C_LDREF, "Ldd_ref": lay.C_LDDREF, "Lddd_ref": lay.C_LDDDREF,
                 "La_ref": lay.C_LAREF, "Ldd": lay.C_LDD, "Lddd": lay.C_LDDD}
    for k, (name, slot) in enumerate(from_cout.items()):
        cout[slot] = 10.0 + k
    meas = np.zeros(lay.M_LEN)
    from_meas = {"m_theta": lay.M_TH, "m_L": lay.M_L, "m_La": lay.M_LA, "m_x": lay.M_X, "m_y": lay.M_Y,
                 "m_contact": lay.M_CONTACT}
    for k, (name, slot) in enumerate(from_meas.items()):
        meas[slot] = 20.0 + k
    want = {**state, **{n: cout[s] for n, s in from_cout.items()}, **{n: meas[s] for n, s in from_meas.items()}}
    assert set(want) == set(pl.TRACE_COLUMNS)
    s = state
    args = (s["t"], s["step"], s["phase"], s["x"], s["y"], s["theta"], s["L"], s["La"], s["xd"], s["yd"],
            s["thetad"], s["Ld"], s["Lad"], s["u_leg"], s["u_hip"], s["grf_n"], s["grf_t"], cout, meas)
    for fill in (pl.trace_row.py_func, pl.trace_row):  # the Python rows (MuJoCo, hardware) and the compiled
        tr = np.full(pl.N_TRACE, math.nan)
        fill(tr, *args)
        assert {c: tr[i] for i, c in enumerate(pl.TRACE_COLUMNS)} == want


@pytest.mark.parametrize("config, extra", [("apex_height.yaml", ()), ("step_length.yaml", "STEP_LENGTH_COLUMNS")])
def test_step_rows_fill_exactly_their_columns(config, extra):
    from frankctl.config.load import load_experiment
    from frankctl.experiments import loop
    from frankctl.sim import plant as pl

    cfg, _ = load_experiment(ROOT / "configs" / config, [])
    row = loop._step_row(0, cfg, np.zeros(pl.HS_LEN), {}, {}, math.nan)
    columns = loop.STEP_COLUMNS + (getattr(loop, extra) if extra else ())
    assert set(row) == set(columns)
    assert tuple(row)[:len(loop.STEP_COLUMNS)] == loop.STEP_COLUMNS
    assert loop.step_columns(cfg) == columns


def test_every_plan_status_is_named_and_documented():
    """steps.csv's plan_status values are planning.apex's PLAN_* names (a bare 3 was once set by
    two planners and named nowhere), and docs/run-format.md says what each means."""
    import re

    from frankctl.planning import apex

    names = {k: v for k, v in vars(apex).items() if k.startswith("PLAN_")}
    assert sorted(names.values()) == list(range(len(names)))
    row = next(line for line in (ROOT / "docs" / "run-format.md").read_text().splitlines()
               if line.startswith("| `plan_status`"))
    documented = {int(n) for n in re.findall(r"(\d) (?:ok|the)", row)}
    assert documented == set(names.values())
    assert "touch-down" in row.split("3 ", 1)[1]

"""frankctl's viability (planning/viability.py) against vibly's (Heim & Badri-Sproewitz, MIT):
its stored plain-SLIP Q-map, and its own SLIP hop map imported from ../shared/anchors/vibly."""
import sys
from pathlib import Path

import numpy as np
import pytest

from frankctl.planning import viability as vb

VIBLY = Path("/work/shared/anchors/vibly")
pytestmark = pytest.mark.skipif(not (VIBLY / "data" / "slip_map.npz").is_file(), reason="no vibly anchor")

# vibly's demo (demos/computeQ_slip.py), whose map data/slip_map.npz stores
M, K, L0, G = 80.0, 8200.0, 1.0, 9.81
E_TOTAL = M * G * 0.85 + 0.5 * M * 5.5 ** 2


def _slip_q(beyond):
    ref = np.load(VIBLY / "data" / "slip_map.npz")
    s_grid, a_grid = ref["s_grid"], ref["a_grid"]
    # vibly's state: the apex's share of potential energy at the demo's total energy
    y = E_TOTAL * s_grid / (M * G)
    xd = np.sqrt(2 * E_TOTAL * (1 - s_grid) / M)
    S, A = np.meshgrid(np.arange(len(s_grid)), a_grid, indexing="ij")
    oy, ox = np.empty(S.size), np.empty(S.size)
    of = np.empty(S.size, dtype=np.int64)
    vb._map_grid(y[S].ravel(), xd[S].ravel(), A.ravel(), np.zeros(S.size), 0.0, vb.slip_params(M, K, L0, G),
                 oy, ox, of)
    fail = of.reshape(S.shape)
    s_next = (M * G * oy / (M * G * oy + 0.5 * M * ox ** 2)).reshape(S.shape)
    q_v, s_v = vb.viable_q([s_next], fail, [s_grid], beyond)
    return ref, fail, s_next, q_v, s_v


@pytest.fixture(scope="module")
def edge():
    return _slip_q("edge")


def test_plain_slip_map_is_vibly_s_cell_for_cell(edge):
    ref, fail, s_next, q_v, s_v = edge
    assert np.array_equal(fail != vb.FAIL_NONE, ref["Q_F"])
    ok = ~ref["Q_F"]
    assert np.array_equal(np.digitize(s_next[ok], ref["s_grid"]), ref["Q_map"][ok])
    # docs/terrain.md: 5066 of 28980 pairs viable, the same cells as vibly's
    assert np.array_equal(q_v, ref["Q_V"]) and q_v.sum() == 5066


def test_next_states_beyond_the_grid_are_outside_by_default(edge):
    ref = edge[0]
    _, _, _, q_v, _ = _slip_q("outside")
    # docs/terrain.md: 140 pairs whose next apex is above the grid's top (s > 0.995) drop out
    assert q_v.sum() == 4926 and not np.any(q_v & ~ref["Q_V"])


def test_hop_map_agrees_with_vibly_s_integration():
    sys.path.insert(0, str(VIBLY))
    try:
        from models import slip
    finally:
        sys.path.remove(str(VIBLY))
    p = {"mass": M, "stiffness": K, "resting_length": L0, "gravity": G, "angle_of_attack": 0.0,
         "actuator_resting_length": 0}
    x0 = slip.reset_leg(np.array([0, 0.85, 5.5, 0, 0, 0, 0], dtype=float), p)
    p["x0"], p["total_energy"] = x0, slip.compute_total_energy(x0, p)
    ref = np.load(VIBLY / "data" / "slip_map.npz")
    i, j = np.nonzero(~ref["Q_F"])
    pick = np.linspace(0, len(i) - 1, 12).astype(int)  # across the pairs that do not fail at once
    worst, n_ok = 0.0, 0
    for s, alpha in zip(ref["s_grid"][i[pick]], ref["a_grid"][j[pick]]):
        x, pn = slip.sa2xp((s, alpha), p)
        x_next, failed = slip.p_map(x, pn)
        y, xd, code = vb.slip_hop(x[1], x[2], alpha, 0.0, 0.0, vb.slip_params(M, K, L0, G))
        assert failed == (code != vb.FAIL_NONE)
        if not failed:
            n_ok += 1
            worst = max(worst, abs(y - x_next[1]), abs(xd - x_next[2]))
    assert n_ok == 12
    # vibly's integration against frankctl's RK4 at 0.25 ms: measured 3.1e-12 m or m/s (docs/terrain.md)
    assert worst < 1e-11

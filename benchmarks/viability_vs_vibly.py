"""frankctl's viable set of the plain SLIP beside vibly's stored one (issue 25), as a figure.

    .venv/bin/python benchmarks/viability_vs_vibly.py OUT.png

vibly (Heim & Badri-Sproewitz, MIT) is read from ../shared/anchors/vibly: its stored map
data/slip_map.npz (demos/computeQ_slip.py's parameters and grids). frankctl's map is computed
here with frankctl.planning.viability on the same grids; nothing of vibly's code is used for it.
Prints the agreement of the two viable sets, cell by cell, for both rules for next states
beyond the grid (tests/planning/test_viability.py pins the figures).
"""
import sys
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from frankctl.planning import viability as vb

VIBLY = Path("/work/shared/anchors/vibly")
M, K, L0, G = 80.0, 8200.0, 1.0, 9.81
E_TOTAL = M * G * 0.85 + 0.5 * M * 5.5 ** 2


def main(out: str) -> None:
    ref = np.load(VIBLY / "data" / "slip_map.npz")
    s_grid, a_grid = ref["s_grid"], ref["a_grid"]
    H, A = np.meshgrid(E_TOTAL * s_grid / (M * G), a_grid, indexing="ij")
    XD = np.sqrt(2 * E_TOTAL / M - 2 * G * H)
    oy, ox = np.empty(H.size), np.empty(H.size)
    of = np.empty(H.size, dtype=np.int64)
    vb._map_grid(H.ravel(), XD.ravel(), A.ravel(), np.zeros(H.size), 0.0, vb.slip_params(M, K, L0, G), oy, ox, of)
    fail = of.reshape(H.shape)
    s_next = (G * oy / (G * oy + 0.5 * ox ** 2)).reshape(H.shape)
    fig = Figure(figsize=(9.6, 3.4))
    FigureCanvasAgg(fig)
    ext = [np.degrees(a_grid[0]), np.degrees(a_grid[-1]), s_grid[0], s_grid[-1]]
    panels = [("vibly (stored slip_map.npz)", ref["Q_V"], ref["Q_F"])]
    for beyond in ("edge", "outside"):
        q_v, _ = vb.viable_q([s_next], fail, [s_grid], beyond)
        agree = np.mean(q_v == ref["Q_V"])
        print(f"beyond={beyond}: {q_v.sum()} viable pairs (vibly {ref['Q_V'].sum()}), "
              f"{100 * agree:.2f} % of {q_v.size} cells agree")
        panels.append((f"frankctl, beyond: {beyond}\n{100 * agree:.2f} % of cells as vibly's", q_v, fail != 0))
    for k, (title, q_v, q_f) in enumerate(panels):
        ax = fig.add_subplot(1, 3, k + 1)
        img = np.where(q_f, 0.5, np.where(q_v, 1.0, 0.0))
        ax.imshow(img, origin="lower", aspect="auto", extent=ext, cmap="gray_r", vmin=0, vmax=1)
        ax.set_title(title, fontsize=8)
        ax.set_xlabel("angle of attack [deg]")
        ax.set_ylabel("apex height share of energy s [-]")
    fig.suptitle("plain SLIP Q-map (black: viable, grey: fails at once)", fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "viability_vs_vibly.png")

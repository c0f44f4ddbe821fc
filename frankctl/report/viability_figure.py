"""The viability figure (vibly's Q-map style): viable states and a state-action slice per step."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .figures import PNG_DPI, STYLE


def viability_figure(res: dict, title: str) -> Figure:
    """Per ground step, two panels: (top) the viable apex states, coloured by the share of
    actions that keep the robot viable; (bottom) the viable (apex height, touch-down angle)
    pairs at the middle forward speed of the grid, take-off energies pooled (viable for some
    energy), and the pairs that fail at once (grey), as vibly draws its Q-maps."""
    import matplotlib

    with matplotlib.rc_context(dict(STYLE)):  # type: ignore[arg-type]
        results = res["results"]
        n = len(results)
        fig = Figure(figsize=(3.2 * n, 5.6))
        FigureCanvasAgg(fig)
        h, xd, th = res["h_apex"], res["xdot"], res["theta_td_deg"]
        j_mid = len(xd) // 2
        n_act = len(th) * len(res["dE_J"])
        for k, r in enumerate(results):
            ax = fig.add_subplot(2, n, k + 1)
            share = r["Q_V"].sum(axis=(2, 3)) / n_act
            share = np.where(r["S_V"], share, np.nan)
            im = ax.pcolormesh(xd, h, share, shading="nearest", vmin=0, vmax=max(1e-9, np.nanmax(share) if
                               np.any(r["S_V"]) else 1), cmap="viridis")
            ax.set_title(f"step {1e3 * r['dy']:+.0f} mm\n{int(r['S_V'].sum())}/{r['S_V'].size} apex states viable")
            ax.set_xlabel("apex forward speed [m/s]")
            ax.set_ylabel("apex height above ground [m]")
            fig.colorbar(im, ax=ax, label="share of viable actions")
            ax2 = fig.add_subplot(2, n, n + k + 1)
            q = r["Q_V"][:, j_mid].any(axis=2).astype(float)
            dead = (r["fail"][:, j_mid] != 0).all(axis=2)
            img = np.where(dead, 0.5, np.where(q > 0, 1.0, 0.0))
            ax2.pcolormesh(th, h, img, shading="nearest", cmap="gray_r", vmin=0, vmax=1)
            ax2.set_title(f"Q slice at {xd[j_mid]:.2f} m/s\nblack: viable, grey: fails at once")
            ax2.set_xlabel("touch-down angle theta_td [deg]")
            ax2.set_ylabel("apex height above ground [m]")
        fig.suptitle(title)
        fig.tight_layout()
        return fig


def save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=PNG_DPI)
    return path

"""The canvas every report figure is drawn on, run and sweep figures alike: Agg canvases on
bare Figures (never pyplot, so no display and no changed backend), the rc style, the size
presets of ``frankctl report --style`` and the files a figure is saved as."""
from __future__ import annotations

import contextlib
import contextvars
from dataclasses import dataclass
from pathlib import Path

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure




PNG_DPI = 110
STYLE = {
    "font.size": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "legend.fontsize": 8,
    "legend.framealpha": 0.8,
    "pdf.fonttype": 42,  # TrueType, embedded whole: papers can edit the labels, pdffonts says "emb yes"
    "svg.fonttype": "none",  # text stays text in SVGs
}


@dataclass(frozen=True)
class Preset:
    """Figure size and resolution for one destination (``frankctl report --style``)."""

    name: str
    width_in: float  # every figure is this wide [in]
    dpi: int  # of the PNG
    font_size: float  # [pt]
    height_scale: float  # heights are the screen layout's times this
    marker_scale: float = 1.0  # marker sizes are the screen layout's times this


# IEEE: one column is 3.5 in (88.9 mm), two columns 7.16 in (181.9 mm); 8 pt is the smallest
# size the template asks for in figures, 300 dpi its raster minimum.
PRESETS = {
    "screen": Preset("screen", 6.4, PNG_DPI, 9.0, 1.0),
    # Markers shrink with the font: at screen sizes on a 3.5 in column, a 40-hop series of
    # 4 pt dots touches its neighbours and hides the line through them.
    "ieee-column": Preset("ieee-column", 3.5, 300, 7.0, 0.75, 0.55),
    "ieee-double": Preset("ieee-double", 7.16, 300, 8.0, 0.85, 0.75),
}
FORMATS = ("png", "pdf", "svg")  # PNG is always written: the page shows it
_preset: contextvars.ContextVar[Preset] = contextvars.ContextVar("preset", default=PRESETS["screen"])


@contextlib.contextmanager
def style(name: str = "screen"):
    """Draw the figures made inside the block with preset ``name`` (a key of PRESETS)."""
    if name not in PRESETS:
        raise ValueError(f"style {name!r} is not one of {', '.join(PRESETS)}")
    preset = PRESETS[name]
    token = _preset.set(preset)
    rc = {**STYLE, "font.size": preset.font_size, "legend.fontsize": preset.font_size - 1,
          "axes.titlesize": preset.font_size, "figure.titlesize": preset.font_size + 1}
    try:
        with matplotlib.rc_context(rc):
            yield preset
    finally:
        _preset.reset(token)


COLORS = matplotlib.colormaps["tab10"].colors

def _ms(size: float) -> float:
    """A marker size [pt] of the screen layout, scaled for the current preset."""
    return size * _preset.get().marker_scale


def fit_title(fig: Figure, text: str) -> None:
    """``text`` as the figure's title, wrapped to the figure's width.

    Constrained layout makes room above the axes for a suptitle but never narrows it: a run
    name of 60 characters after the figure's name ran off both edges of the canvas.
    """
    import textwrap

    size = matplotlib.rcParams["figure.titlesize"]
    if isinstance(size, str):
        size = matplotlib.font_manager.FontProperties(size=size).get_size_in_points()
    # 0.6 em is a wide average glyph of DejaVu Sans (the wider the guess, the safer)
    chars = max(20, int(fig.get_figwidth() * 72 / (0.6 * float(size))))
    lines = []
    for part in text.split("\n"):
        lines += textwrap.wrap(part, chars, break_long_words=True, break_on_hyphens=False) or [""]
    fig.suptitle("\n".join(lines))


class Skip(Exception):
    """A figure that this run's data cannot support; the message says which columns are missing."""


def agg_figure(size: tuple[float, float]) -> Figure:
    """A bare Figure on its own Agg canvas, constrained layout, ``size`` [in]: no pyplot state, so
    no display is needed and the session's backend is left alone."""
    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _new_figure(nrows: int, ncols: int = 1, *, size: tuple[float, float], sharex=True):
    """A figure laid out for the screen at ``size`` [in], resized to the current preset's width."""
    preset = _preset.get()
    w, h = size
    if preset.name != "screen":
        h = max(1.6, h * preset.height_scale * (preset.width_in / 6.4) ** 0.5)
        w = preset.width_in
    fig = agg_figure((w, h))
    axes = fig.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return fig, axes


def _outside(artist, box, renderer) -> bool:
    e = artist.get_window_extent(renderer)
    return e.x0 < box.x0 - 1 or e.x1 > box.x1 + 1


def fit_legends(fig: Figure) -> None:
    """Fewer legend columns until each legend fits across the canvas.

    A legend's row of entries is as wide as its labels, which hold run names and numbers no
    layout can foresee ("mean ± std (feasible) = -92 ± 30 µm" ran off Fig. 7's right edge);
    constrained layout moves legends but never wraps them. Costs a draw per narrowing, and one
    draw when every legend fits.
    """
    legends = [a.get_legend() for a in fig.axes if a.get_legend() is not None] + list(fig.legends)
    if not legends:
        return
    for _ in range(8):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        wide = [leg for leg in legends if _outside(leg, fig.bbox, renderer)]
        if not wide:
            return
        for leg in wide:
            if leg._ncols > 1:
                _rebuild(leg, leg._ncols - 1)
            else:  # one column and still too wide: a run name longer than the canvas
                share = fig.bbox.width / max(leg.get_window_extent(renderer).width, 1.0)
                _rebuild(leg, 1, wrap=share * 0.9)


def _wrap_label(text: str, width: int) -> str:
    """``text`` broken into lines of ``width`` characters, never inside $mathtext$."""
    import re
    import textwrap

    nbsp = "\u00a0"
    protected = re.sub(r"\$[^$]*\$", lambda m: m.group(0).replace(" ", nbsp), text)
    lines = textwrap.wrap(protected, width, break_long_words=True, break_on_hyphens=False)
    return "\n".join(lines).replace(nbsp, " ")


def _rebuild(leg, ncols: int, wrap: float | None = None) -> None:
    """The legend in ``ncols`` columns, labels wrapped to ``wrap`` of their length. set_ncols
    alone only takes effect when the legend's box is rebuilt, which matplotlib does in the
    constructor; the entries are rebuilt from the legend's own handles, which carry every style
    the originals had."""
    handles, labels = list(leg.legend_handles), [t.get_text() for t in leg.get_texts()]
    if wrap is not None:  # the longest label sets the width; shorter ones stay whole
        width = max(16, int(max(len(t) for t in labels) * wrap))
        labels = [_wrap_label(t, width) for t in labels]
    title = leg.get_title().get_text()
    leg.set_ncols(ncols)
    loc = leg._loc
    leg._init_legend_box(handles, labels, getattr(leg, "_markerfirst", True))
    leg._set_loc(loc)  # the new box must be placed where the old one was
    if title:
        leg.set_title(title)


def save_figure(fig: Figure, out_dir: Path, stem: str, fmt: str = "pdf") -> list[Path]:
    """PNG (for the page) plus ``fmt`` if it is "pdf" or "svg"; returns the paths written."""
    if fmt not in FORMATS:
        raise ValueError(f"format {fmt!r} is not one of {', '.join(FORMATS)}")
    fit_legends(fig)
    paths = [out_dir / f"{stem}.png"]
    fig.savefig(paths[0], dpi=_preset.get().dpi)
    if fmt != "png":
        paths.append(out_dir / f"{stem}.{fmt}")
        # The PNG's draw already placed the axes (in figure fractions, so independent of dpi);
        # freezing them spares the vector file a second constrained-layout solve.
        fig.set_layout_engine("none")
        fig.savefig(paths[1])
    return paths

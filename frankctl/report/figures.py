"""The paper's figures (2, 4, 5, 6, 7) and a few more, drawn from a run's CSVs alone: the
figure API (one call per figure, ``api.figures``) and :func:`make_figures`, which draws every
figure a report's runs support.

Each builder takes loaded runs and returns a matplotlib Figure, or raises Skip with a reason
when the columns it needs are absent (an apex-height run has no step-length columns, an
interrupted run may have no trace), so a report degrades to the figures its data supports.
The builders live by purpose: paper_figures (Fig. 2, 4-7), diagnostics (adaptation, phase
portraits, current use, overlays), animation, link_figures (hardware runs); canvas holds the
style they share with sweep_figures.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

from matplotlib.figure import Figure

from .rundir import LoadedRun, load_run
from .animation import (ANIM_DPI, ANIM_FPS, ANIM_FRAME_DT_S, ANIM_MAX_FRAMES, BODY_H_M, BODY_W_M, animate_hops)
from .canvas import COLORS, FORMATS, PNG_DPI, PRESETS, Preset, STYLE, Skip, save_figure, style
from .diagnostics import (ADAPTED, adaptation, current_use, overlay_caption, overlay_label, phase_portrait,
                          stance_overlay)
from .figure_data import WHOLE_RUN_MAX_POINTS, _list, default_hops, safe_stem, select_hops, stance_hops
from .link_figures import DEADLINE_MS, LINK_KEY, U32, horizon_coverage, link_caption, link_figure
from .paper_figures import (HOLD_SPEED_M_S, LOG_FLOOR_PCT, VERTICAL_XDOT_M_S, actuator_profile,
                            actuator_profile_caption, apex_comparison, apex_comparison_caption, apex_tracking,
                            comparison_title, is_fig2, policy_marks, stance_tracking, stance_tracking_caption,
                            step_lengths, truth)
from .terrain_figures import terrain_caption, terrain_footholds

# The figure API (frankctl.api.figures): every name this module had before the builders moved
# into modules by purpose, so `figures.X` still reaches them.
__all__ = [
    "ADAPTED", "ANIM_DPI", "APEX_COMPARISON", "APEX_COMPARISON_FIG2", "ANIM_FPS", "ANIM_FRAME_DT_S", "ANIM_MAX_FRAMES", "BODY_H_M", "BODY_W_M",
    "COLORS", "DEADLINE_MS", "FORMATS", "FigureFile", "FigureSet", "HOLD_SPEED_M_S", "LINK_KEY",
    "LOG_FLOOR_PCT", "PNG_DPI", "PRESETS", "Preset", "STYLE", "Skip", "U32", "VERTICAL_XDOT_M_S",
    "WHOLE_RUN_MAX_POINTS", "actuator_profile", "actuator_profile_caption", "adaptation",
    "adaptation_figure", "animate_hops", "apex_comparison", "apex_comparison_caption", "apex_tracking",
    "comparison_title", "current_figure", "is_fig2", "current_use", "default_hops", "fig2_comparison",
    "fig4_stance", "fig5_apex", "fig6_actuator", "fig7_steps", "horizon_coverage", "link_caption",
    "link_figure", "link_figure_for", "make_figures", "overlay_caption", "overlay_figure",
    "overlay_label", "phase_figure", "phase_portrait", "policy_marks", "safe_stem", "save_figure",
    "select_hops", "stance_hops", "stance_overlay", "stance_tracking", "stance_tracking_caption",
    "step_lengths", "style", "terrain_caption", "terrain_figure", "terrain_footholds", "truth"
]


APEX_COMPARISON_FIG2 = "fig2_apex_error_comparison"  # the baseline against PFL: the paper's Fig. 2
APEX_COMPARISON = "apex_comparison"  # any other runs compared


@dataclass
class FigureFile:
    key: str  # file stem, e.g. "fig4_stance_tracking" or "fig4_stance_tracking_<run>"
    title: str
    caption: str
    run: str | None  # None for figures spanning all runs
    files: list[Path] = field(default_factory=list)
    base: str = ""  # the figure's kind ("fig4_stance_tracking"), same for every run

    @property
    def image(self) -> Path:
        """The file to show on the page (PNG, or the GIF of an animation)."""
        for path in self.files:
            if path.suffix in (".png", ".gif"):
                return path
        return self.files[0]


@dataclass
class FigureSet:
    figures: list[FigureFile] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # expected absences, e.g. no Fig. 7
    warnings: list[str] = field(default_factory=list)  # unexpected failures


# --- public API: one call per figure ------------------------------------------------------


def _as_run(run: LoadedRun | Path | str) -> LoadedRun:
    return run if isinstance(run, LoadedRun) else load_run(Path(run))


def _hops_for(run: LoadedRun, hops: Sequence[int] | None) -> list[int]:
    return select_hops(run, hops, [])


def fig2_comparison(runs: Sequence[LoadedRun | Path | str]) -> Figure:
    """Fig. 2: apex height and error per hop of several runs (vertical / forward columns)."""
    return apex_comparison([_as_run(r) for r in runs])


def fig4_stance(run: LoadedRun | Path | str, hops: Sequence[int] | None = None) -> Figure:
    """Fig. 4: L, L̇, L̈ against their references in stance of ``hops`` (default: three)."""
    run = _as_run(run)
    return stance_tracking(run, _hops_for(run, hops))


def fig5_apex(run: LoadedRun | Path | str) -> Figure:
    """Fig. 5: commanded and achieved apex height, apex error [% of clearance], apex speed."""
    return apex_tracking(_as_run(run))


def fig6_actuator(run: LoadedRun | Path | str, hops: Sequence[int] | None = None) -> Figure:
    """Fig. 6: planned L_lin(t) with its L_a0 and t_s against the actual L_a."""
    run = _as_run(run)
    return actuator_profile(run, _hops_for(run, hops))


def fig7_steps(run: LoadedRun | Path | str) -> Figure:
    """Fig. 7: commanded, planned and achieved step lengths, and their errors [mm]."""
    return step_lengths(_as_run(run))


def terrain_figure(run: LoadedRun | Path | str) -> Figure:
    """A foothold run's terrain, planned and achieved footholds and hip path (terrain_figures.py)."""
    return terrain_footholds(_as_run(run))


def current_figure(run: LoadedRun | Path | str, hops: Sequence[int] | None = None) -> Figure:
    """Where in stance the leg current saturates, and for how long per hop."""
    run = _as_run(run)
    return current_use(run, _hops_for(run, hops))


def phase_figure(run: LoadedRun | Path | str, hops: Sequence[int] | None = None) -> Figure:
    """Leg (L, L̇) in stance and hip (y, ẏ) phase portraits."""
    run = _as_run(run)
    return phase_portrait(run, _hops_for(run, hops))


def adaptation_figure(run: LoadedRun | Path | str) -> Figure:
    """The planner's targets minus the commands per hop (what the adaptation learnt)."""
    return adaptation(_as_run(run))


def overlay_figure(runs: Sequence[LoadedRun | Path | str], hops: Sequence[int] | None = None) -> Figure:
    """One hop of several runs on shared axes (L, L_a, u_leg)."""
    return stance_overlay([_as_run(r) for r in runs], hops)


def link_figure_for(run: LoadedRun | Path | str) -> Figure:
    """The hardware link of a run-hardware run (Skip for simulated runs)."""
    return link_figure(_as_run(run))


# --- all figures ----------------------------------------------------------------------------


def make_figures(
    runs: Sequence[LoadedRun],
    out_dir: Path,
    hops: Sequence[int] | None = None,
    animate: bool = True,
    style_name: str = "screen",
    fmt: str = "pdf",
    progress: Callable[[str], None] | None = None,
) -> FigureSet:
    """Draw every figure the runs' data supports into ``out_dir``.

    ``style_name`` is a key of PRESETS, ``fmt`` the file written next to each PNG (FORMATS);
    ``progress`` is called with each figure's file stem before it is drawn.
    """
    say = progress or (lambda _msg: None)
    out_dir.mkdir(parents=True, exist_ok=True)
    result = FigureSet()
    several = len(runs) > 1

    def stem(base: str, run: LoadedRun | None) -> str:
        return f"{base}_{safe_stem(run.name)}" if (run is not None and several) else base

    def attempt(key: str, title: str, caption: str | Callable[[], str], run: LoadedRun | None,
                build: Callable[[], Figure]) -> None:
        who = f"{run.name}: " if run is not None and several else ""
        say(stem(key, run))
        try:
            with style(style_name):
                fig = build()
                files = save_figure(fig, out_dir, stem(key, run), fmt)
            text = caption() if callable(caption) else caption
        except Skip as why:
            result.skipped.append(f"{who}{title} not drawn: {why}")
            return
        except Exception as exc:  # one broken figure must not cost the whole report
            result.warnings.append(f"{who}{title} failed: {type(exc).__name__}: {exc}")
            return
        result.figures.append(FigureFile(stem(key, run), title, text,
                                         run.name if run else None, files, base=key))

    if several:
        # named fig2_ only when it is the paper's Fig. 2 (the PID baseline against PFL, which
        # replicate's page links); other comparisons are named by what they show
        attempt(APEX_COMPARISON_FIG2 if is_fig2(runs) else APEX_COMPARISON,
                f"Apex tracking, {comparison_title(runs)}"
                + (" (Fig. 2)" if is_fig2(runs) else ""),
                lambda: apex_comparison_caption(runs), None, lambda: apex_comparison(runs))
        attempt("overlay_stance", "Stance of one hop, runs overlaid",
                lambda: overlay_caption(runs, hops), None, lambda: stance_overlay(runs, hops))

    for run in runs:
        chosen = select_hops(run, hops, result.warnings)
        attempt("fig4_stance_tracking", "Stance tracking (Fig. 4)",
                lambda: stance_tracking_caption(run, chosen), run,
                lambda: stance_tracking(run, chosen))
        attempt("fig5_apex_tracking", "Apex tracking (Fig. 5)",
                "Commanded against achieved apex height and apex forward speed per hop; the error "
                "is a percentage of the commanded clearance h_cmd − L0 − ground, its band mean ± "
                "std; hatched, the paper's hardware result (its Fig. 5: 1.6 % ± 1.3 %), the "
                "reference a run is judged against; grey hops had commands out of reach.", run,
                lambda: apex_tracking(run))
        attempt("adaptation", "Adaptation",
                "The planner's target minus the command per hop: the model error learnt hop by hop "
                "(docs/robustness.md). Zero is the paper's planner, which aims at the command.",
                run, lambda: adaptation(run))
        attempt("fig6_actuator_profile", "Actuator profile (Fig. 6)",
                lambda: actuator_profile_caption(run, chosen), run,
                lambda: actuator_profile(run, chosen))
        attempt("fig7_step_lengths", "Step lengths (Fig. 7)",
                "Commanded step length, the optimizer's prediction and the achieved step length, "
                "and below the errors against the command in millimetres (the summary table's unit); grey hops were "
                "infeasible commands; hop 1 has no previous foothold, so no step length. Hops are "
                "counted from 1 (steps.csv from 0).", run,
                lambda: step_lengths(run))
        if isinstance(run.config.get("terrain"), dict):  # no terrain, nothing to show: no skip note
            attempt("terrain_footholds", "Terrain and footholds", lambda: terrain_caption(run), run,
                    lambda: terrain_footholds(run))
        attempt("phase_portrait", "Phase portraits",
                f"Leg length against its rate in stance (grey: all hops; colour: hops "
                f"{_list(chosen)}, black dashed their references) and hip height against vertical "
                f"speed over the whole run.", run, lambda: phase_portrait(run, chosen))
        attempt("current_use", "Leg current in stance",
                f"|u_leg| against time since touch-down in every stance (grey; colour: hops "
                f"{_list(chosen)}), ticks at the current limit u_max marked red: where in stance "
                f"the current saturates; below, how long each stance spends at the limit.", run,
                lambda: current_use(run, chosen))
        if run.source == "hardware":  # a simulated run has no link: nothing to show, no skip note
            attempt(LINK_KEY, "Link", lambda: link_caption(run), run, lambda: link_figure(run))
        if animate:
            anim_hops = (select_hops(run, hops, [], n=2) if hops is not None
                         else _middle_pair(stance_hops(run)))
            say(f"{stem('animation', run)} (GIF, the slowest part; --no-animation skips it)")
            _animate(result, run, anim_hops, out_dir / f"{stem('animation', run)}.gif",
                     stem("animation", run), several)
    return result


def _animate(result: FigureSet, run: LoadedRun, hops: list[int], path: Path, key: str,
             several: bool) -> None:
    who = f"{run.name}: " if several else ""
    try:
        with style("screen"):
            speed = animate_hops(run, hops, path)
    except Skip as why:
        result.skipped.append(f"{who}Animation not made: {why}")
        return
    except Exception as exc:
        result.warnings.append(f"{who}Animation failed: {type(exc).__name__}: {exc}")
        return
    result.figures.append(FigureFile(
        key, "Animation", f"Hops {_list(hops)} to scale, played at {speed:.2g}× "
        f"real time: leg from foot to hip, body box at the hip, ground under each foothold.",
        run.name, [path], base="animation"))


def _middle_pair(available: list[int]) -> list[int]:
    if len(available) <= 2:
        return list(available)
    mid = len(available) // 2
    return available[mid - 1: mid + 1]

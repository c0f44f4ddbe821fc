"""Terrain as data (issue 25): stepping stones, height profiles and seeded generators.

Numbers in, numbers out. A terrain is a sorted list of *segments* ``[x0, x1, y0, y1]`` [m]: the
ground over x0 <= x <= x1 runs linearly from y0 to y1; where no segment is there is a gap (no
ground: a foot that goes down there falls). Stones are segments with y0 = y1, a profile is a
chain of touching segments, and a riser of stairs is two touching segments of different heights
(a wall at the shared x). The plant reads the compiled array form (:func:`segments_array`)
through sim/terrain_contact.py's compiled lookups. numpy is imported where it is used, so that
the config schema (``frankctl config keys``) loads without it.

Heights may be given as a fraction of L0 (``units: L0``); :meth:`TerrainCfg.segments` turns them
into metres. Generators draw from ``numpy.random.default_rng(seed)``, so a seed names a course.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    import numpy as np

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

# The start and end platforms of generated courses reach this far [m]: any run ends first.
FAR_M = 1.0e3
MAX_SEGMENTS = 10_000
MAX_HEIGHT_M = 1.0   # |terrain height| [m], as config.GroundCfg.heights


class TerrainCfg(BaseModel):
    """The ground as data. ``kind``:

    - ``stones``: ``stones: [[x0, x1, height], ...]`` [m]; gaps between them.
    - ``profile``: ``points: [[x, y], ...]``, linear between points, x increasing; no ground
      outside [first x, last x].
    - ``random_stones``: ``n`` stones ``width_m`` wide, gaps drawn uniformly in
      [gap_min_m, gap_max_m], heights uniformly in +-``height`` (after a start platform up to
      ``start_m`` at height 0, and an end platform).
    - ``stairs``: a start platform up to ``start_m``, then ``n`` treads ``width_m`` long, each
      ``height`` above the last (negative: down), then the last tread goes on.
    - ``random_heights``: as ``random_stones`` without gaps (touching treads of random height).

    ``units: L0`` reads every height (stones, points' y, ``height``) as a fraction of the robot's
    leg length L0; x is always in metres. ``file:`` names a YAML file with these keys instead
    (relative to the config), read and checked like the config itself.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["stones", "profile", "random_stones", "stairs", "random_heights"] = Field(
        description="stones (intervals with heights), profile (x, y points), or a seeded generator: "
        "random_stones, stairs, random_heights (docs/terrain.md)")
    units: Literal["m", "L0"] = Field("m", description="heights in metres, or as a fraction of L0")
    stones: list[tuple[float, float, float]] = Field(default_factory=list, max_length=MAX_SEGMENTS,
                                                     description="stones: [x0, x1, height] each [m, m, units]")
    points: list[tuple[float, float]] = Field(default_factory=list, max_length=MAX_SEGMENTS + 1,
                                              description="profile: [x, y] points [m, units]")
    seed: int | None = Field(None, ge=0, description="generators: course seed; default the run's seed [-]")
    n: int = Field(20, ge=1, le=MAX_SEGMENTS - 2, description="generators: number of stones or treads [-]")
    start_m: float = Field(0.4, ge=-10, le=10, allow_inf_nan=False,
                           description="generators: the start platform ends here [m]")
    width_m: float = Field(0.06, gt=0, le=10, allow_inf_nan=False, description="generators: stone/tread width [m]")
    gap_min_m: float = Field(0.05, ge=0, le=10, allow_inf_nan=False, description="random_stones: smallest gap [m]")
    gap_max_m: float = Field(0.20, ge=0, le=10, allow_inf_nan=False, description="random_stones: largest gap [m]")
    height: float = Field(0.0, ge=-1, le=1, allow_inf_nan=False,
                          description="random_*: heights uniform in +-height; stairs: rise per tread [units]")

    @field_validator("stones", "points")
    @classmethod
    def _finite(cls, v, info):
        for i, row in enumerate(v):
            if not all(math.isfinite(c) for c in row):
                raise ValueError(f"item {i} = {list(row)} must be finite")
            if any(abs(c) > 10 * FAR_M for c in row):
                raise ValueError(f"item {i} = {list(row)} must be within +-{10 * FAR_M:g}")
        return v

    @model_validator(mode="after")
    def _shape(self) -> "TerrainCfg":
        if self.kind == "stones":
            if not self.stones:
                raise _Keyed("stones", self.stones, "kind 'stones' needs a non-empty list of [x0, x1, height]")
            for i, (x0, x1, _) in enumerate(self.stones):
                if not x1 > x0:
                    raise _Keyed(f"stones.{i}", list(self.stones[i]), "a stone needs x1 > x0")
                if i and x0 < self.stones[i - 1][1]:
                    raise _Keyed(f"stones.{i}", list(self.stones[i]),
                                 f"stones must be sorted and must not overlap (the last one ends at "
                                 f"x = {self.stones[i - 1][1]:g})")
        if self.kind == "profile":
            if len(self.points) < 2:
                raise _Keyed("points", self.points, "kind 'profile' needs at least 2 [x, y] points")
            for i in range(1, len(self.points)):
                if not self.points[i][0] > self.points[i - 1][0]:
                    raise _Keyed(f"points.{i}", list(self.points[i]), "x must increase from point to point")
        if self.kind == "random_stones" and self.gap_max_m < self.gap_min_m:
            raise _Keyed("gap_max_m", self.gap_max_m, f"must be at least gap_min_m = {self.gap_min_m:g}")
        return self

    def segments(self, L0: float, seed: int = 0) -> "np.ndarray":
        """The terrain as an (n, 4) array of segments [x0, x1, y0, y1] in metres (see module doc)."""
        import numpy as np

        scale = L0 if self.units == "L0" else 1.0
        rng = np.random.default_rng(self.seed if self.seed is not None else seed)
        rows: list[tuple[float, float, float, float]] = []
        if self.kind == "stones":
            rows = [(x0, x1, h * scale, h * scale) for x0, x1, h in self.stones]
        elif self.kind == "profile":
            pts = self.points
            rows = [(pts[i][0], pts[i + 1][0], pts[i][1] * scale, pts[i + 1][1] * scale)
                    for i in range(len(pts) - 1)]
        else:
            rows = [(-FAR_M, self.start_m, 0.0, 0.0)]
            x, y = self.start_m, 0.0
            for _ in range(self.n):
                if self.kind == "random_stones":
                    x += rng.uniform(self.gap_min_m, self.gap_max_m)
                if self.kind == "stairs":
                    y += self.height * scale
                else:
                    y = rng.uniform(-1.0, 1.0) * self.height * scale
                rows.append((x, x + self.width_m, y, y))
                x += self.width_m
            if self.kind == "stairs":
                rows[-1] = (rows[-1][0], FAR_M, y, y)  # the top (or bottom) goes on
            else:
                x += rng.uniform(self.gap_min_m, self.gap_max_m) if self.kind == "random_stones" else 0.0
                rows.append((x, FAR_M, 0.0, 0.0))
        seg = np.array(rows, dtype=float)
        too_high = np.abs(seg[:, 2:]).max()
        if too_high > MAX_HEIGHT_M:
            raise _Keyed("height" if self.kind not in ("stones", "profile") else self.kind, too_high,
                         f"makes a ground height of {too_high:g} m; terrain heights must be within "
                         f"+-{MAX_HEIGHT_M:g} m")
        return seg


class _Keyed(ValueError):
    """A terrain rule that knows its key below ``terrain.`` (config.format_validation_error reads
    ``key``, ``value`` and ``rule`` of any such error)."""

    def __init__(self, key: str, value, rule: str):
        self.key, self.value, self.rule = f"terrain.{key}", value, rule
        super().__init__(f"{self.key} = {value!r}: {rule}")


def load_terrain_file(path: str | Path) -> dict:
    """A terrain file's mapping (frankctl.userfiles: size, encoding and YAML rules)."""
    from frankctl.userfiles import read_yaml_mapping

    return read_yaml_mapping(Path(path), what="terrain file")


# --------------------------------------------------------------------------- lookups

def segments_array(seg: "np.ndarray") -> "np.ndarray":
    """The flat form the compiled plant carries: [n, x0, x1, y0, y1, x0, ...]."""
    import numpy as np

    seg = np.asarray(seg, dtype=float).reshape(-1, 4)
    return np.concatenate(([float(seg.shape[0])], seg.ravel()))


def height(seg: "np.ndarray", x: float) -> float:
    """Ground height at x [m], NaN over a gap (for planners and figures); at a shared end the
    later segment's, as the plant's lookup (sim/terrain_contact.segment_at)."""
    found = None
    for x0, x1, y0, y1 in seg:
        if x0 <= x <= x1:
            found = (x0, x1, y0, y1)
    if found is None:
        return math.nan
    x0, x1, y0, y1 = (float(v) for v in found)
    return y0 if y0 == y1 or x1 <= x0 else y0 + (y1 - y0) * (x - x0) / (x1 - x0)


def stone_centres(seg: "np.ndarray", x_from: float = -math.inf) -> "np.ndarray":
    """(x, height) of the middle of every flat segment shorter than 1 m that starts after
    ``x_from`` [m]: the footholds of the default rule (aim at each stone's centre, in order)."""
    import numpy as np

    seg = np.asarray(seg, dtype=float).reshape(-1, 4)
    keep = (seg[:, 1] - seg[:, 0] < 1.0) & (seg[:, 0] > x_from) & (seg[:, 2] == seg[:, 3])
    s = seg[keep]
    return np.column_stack((0.5 * (s[:, 0] + s[:, 1]), s[:, 2]))


# the foothold rule's price of a step outside foothold_step_range, per m^2 of its distance to
# the range, against 1 per m^2 of deviation from the nominal step: a step leaves the range only
# where no sequence of stones keeps it in
OUT_OF_RANGE_WEIGHT = 1.0e4


def pick_stones(centres: "np.ndarray", step_m: float, x_from: float,
                step_range: tuple[float, float] = (0.0, math.inf)) -> "np.ndarray":
    """The foothold rule with a nominal step: the sequence of stones from x_from to the last
    stone whose steps stay in step_range = (min, max) [m] and are nearest the nominal step
    step_m in the sum of squared deviations (dynamic programming over the stones ahead).

    So a stone is skipped only where the steps over it are nearer the nominal step than the
    steps onto it (two steps shorter than step_m, or one shorter than min), and a step leaves
    the range only where every sequence has one that does (the one nearest the range wins:
    OUT_OF_RANGE_WEIGHT)."""
    import numpy as np

    lo, hi = step_range
    ahead = centres[centres[:, 0] > x_from + 1e-9]
    n = len(ahead)
    if not n:
        return np.zeros((0, 2))
    xs = np.concatenate(([x_from], ahead[:, 0]))
    cost = np.full(n + 1, np.inf)
    prev = np.full(n + 1, -1, dtype=int)
    cost[0] = 0.0
    for i in range(1, n + 1):
        # predecessors up to two maximal steps back (further is never cheaper), and at least one
        j = i - 1
        while j >= 0 and (j == i - 1 or xs[i] - xs[j] <= 2.0 * hi):
            d = xs[i] - xs[j]
            out = max(lo - d, 0.0) + max(d - hi, 0.0)
            c = cost[j] + (d - step_m) ** 2 + OUT_OF_RANGE_WEIGHT * out ** 2
            if c < cost[i]:
                cost[i], prev[i] = c, j
            j -= 1
    path, i = [], n
    while i > 0:
        path.append(i - 1)
        i = prev[i]
    return ahead[path[::-1]].reshape(-1, 2)


def foothold_targets(cfg) -> "np.ndarray":
    """(x, ground height) of the foothold task's targets: foothold k + 1 is row k (foothold 0 is
    the release's landing). ``commands.footholds`` if given; else every stone's centre, or with
    ``commands.foothold_step`` the stones :func:`pick_stones` picks from where the release lands
    (:func:`release_landing_x`)."""
    import numpy as np

    seg = cfg.terrain.segments(cfg.robot.L0, cfg.seed)
    c = cfg.commands
    if c.footholds:
        xs = np.asarray(c.footholds, dtype=float)
        return np.column_stack((xs, [height(seg, x) for x in xs]))
    centres = stone_centres(seg)
    if c.foothold_step:
        return pick_stones(centres, c.foothold_step, release_landing_x(cfg), c.foothold_step_range)
    return centres


def release_landing_x(cfg) -> float:
    """Where the foot of the release (an apex at x = 0, cfg.initial) lands on flat ground at 0
    [m]: a ballistic fall under g with the leg at touchdown.theta0_deg. The rule's first step
    counts from here; the boom's effective gravity moves the true landing by about a mm, which
    only the choice of the first stone sees."""
    th = math.radians(cfg.touchdown.theta0_deg)
    L0 = cfg.robot.L0
    fall = max(cfg.initial.y_apex - L0 * math.cos(th), 0.0)
    return cfg.initial.xdot * math.sqrt(2.0 * fall / cfg.robot.g) - L0 * math.sin(th)

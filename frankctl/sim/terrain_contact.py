"""Where the flying foot meets a terrain (frankctl/terrain.py), for the compiled plant.

Each flight substep asks :func:`flight_ground` for the ground height its contact guard uses:
the height under the foot at the substep's end. A foot that crosses into a higher segment
below its edge has struck the side of a stone (or a stair's riser), and a foot over a gap below
both of its edges can land on neither: both are falls, reported with the foot's x. On a sloped
profile the height is the one at the substep's end, off by at most slope x the foot's travel in
one substep (0.5 mm at 1 m/s and the default 2 substeps of 1 ms).
"""
import math

from numba import njit

# the guard's ground where there is none: no foot reaches it, so no contact is found
NO_GROUND = -1.0e3
TERRAIN_OK, TERRAIN_GAP, TERRAIN_EDGE = 0, 1, 2


@njit(cache=True)
def segment_at(tr, base, x):
    """Index of the segment over x in the flat form ``tr[base:]``, or -1 over a gap.

    Segments are sorted and do not overlap; at a shared end (a riser, or a profile's vertex) the
    later segment wins, so a foot reaching a riser from below meets the higher tread."""
    n = int(tr[base])
    lo, hi = 0, n - 1
    found = -1
    while lo <= hi:  # the last segment with x0 <= x
        mid = (lo + hi) // 2
        if tr[base + 1 + 4 * mid] <= x:
            found = mid
            lo = mid + 1
        else:
            hi = mid - 1
    if found >= 0 and x <= tr[base + 2 + 4 * found]:
        return found
    return -1


@njit(cache=True)
def height_on(tr, base, i, x):
    """Ground height [m] of segment i at x (linear between its ends)."""
    o = base + 1 + 4 * i
    x0, x1, y0, y1 = tr[o], tr[o + 1], tr[o + 2], tr[o + 3]
    if y0 == y1 or x1 <= x0:
        return y0
    return y0 + (y1 - y0) * (x - x0) / (x1 - x0)


@njit(cache=True)
def gap_floor(tr, base, x):
    """Over a gap at x: the lower of the two edges around it [m] (a foot below both can land on
    neither); -inf with no ground on either side."""
    n = int(tr[base])
    left, right = -math.inf, -math.inf
    for i in range(n):
        o = base + 1 + 4 * i
        if tr[o + 1] < x:
            left = tr[o + 3]
        elif tr[o] > x:
            right = tr[o + 2]
            break
    if left == -math.inf:
        return right
    if right == -math.inf:
        return left
    return min(left, right)


@njit(cache=True, inline="always")
def flight_ground(X, Xn, tr, base, L0):
    """(ground height [m] for this substep's guard, TERRAIN_* verdict, foot x [m]) for the flight
    step X -> Xn over the terrain in ``tr[base:]`` (terrain.segments_array's form)."""
    fx0 = X[0] - L0 * math.sin(X[2])
    fy0 = X[1] - L0 * math.cos(X[2])
    fx1 = Xn[0] - L0 * math.sin(Xn[2])
    fy1 = Xn[1] - L0 * math.cos(Xn[2])
    i1 = segment_at(tr, base, fx1)
    if i1 < 0:
        if fy1 < gap_floor(tr, base, fx1):
            return NO_GROUND, TERRAIN_GAP, fx1
        return NO_GROUND, TERRAIN_OK, fx1
    h1 = height_on(tr, base, i1, fx1)
    i0 = segment_at(tr, base, fx0)
    if i0 != i1:
        o = base + 1 + 4 * i1
        forward = fx1 >= fx0
        xe = tr[o] if forward else tr[o + 1]
        he = tr[o + 2] if forward else tr[o + 3]
        before = -math.inf if i0 < 0 else height_on(tr, base, i0, xe)
        if he > before + 1e-12:  # a wall: where was the foot when it reached the edge?
            w = (xe - fx0) / (fx1 - fx0) if fx1 != fx0 else 1.0
            if fy0 + w * (fy1 - fy0) < he:
                return NO_GROUND, TERRAIN_EDGE, xe
    return h1, TERRAIN_OK, fx1

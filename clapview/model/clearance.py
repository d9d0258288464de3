"""Clearances between the figure's parts, to show that no part passes through another.

Each function returns, per frame, a lower bound on the gap between two parts' surfaces
(exact for capsule pairs of constant radius and for capsule-slab pairs); a negative value
means the parts may overlap. Vectorised over frames.
"""

import itertools
from dataclasses import replace

import numpy as np

_SEARCH_STEPS = 48  # golden-section steps: the bracket shrinks to 0.618^48 ~ 1e-10


def _dot(a, b):
    """Dot products over the last axis (of length 3): written out, 2.5x einsum's speed on
    these broadcast arrays."""
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def _segment_closest_parameters(p0, p1, q0, q1):
    """Parameters s, t in [0, 1] of the closest points of segments p0p1 and q0q1
    (Ericson, Real-Time Collision Detection, 5.1.9), for arrays of segments."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, b = _dot(d1, d1), _dot(d2, d2), _dot(d1, d2)
    f, c = _dot(d2, r), _dot(d1, r)
    denominator = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denominator > 1e-15, np.clip((b * f - c * e) / denominator, 0, 1), 0.0)
        s = np.where(a > 1e-15, s, 0.0)
        t = np.where(e > 1e-15, (b * s + f) / e, 0.0)
        s = np.where(t < 0, np.where(a > 1e-15, np.clip(-c / a, 0, 1), 0.0), s)
        s = np.where(t > 1, np.where(a > 1e-15, np.clip((b - c) / a, 0, 1), 0.0), s)
    return s, np.clip(t, 0, 1)


_FRAMES_A_BLOCK = 1024  # pieces x pieces x frames arrays stay in cache: 3x faster than whole


def capsule_capsule(p0, p1, radii_p, q0, q1, radii_q, pieces=16):
    """Gap between two tapered capsules, as a lower bound.

    A tapered capsule is split into `pieces` sub-capsules, each taken at its larger end
    radius, so the bound is below the true gap by at most the radius change of one piece.
    Frames (the leading axis of the end points) are taken a block at a time.
    """
    p0, p1, q0, q1 = np.broadcast_arrays(*(np.atleast_2d(x) for x in (p0, p1, q0, q1)))
    return np.concatenate([
        _capsule_capsule(p0[k:k + _FRAMES_A_BLOCK], p1[k:k + _FRAMES_A_BLOCK], radii_p,
                         q0[k:k + _FRAMES_A_BLOCK], q1[k:k + _FRAMES_A_BLOCK], radii_q, pieces)
        for k in range(0, len(p0), _FRAMES_A_BLOCK)])


def _capsule_capsule(p0, p1, radii_p, q0, q1, radii_q, pieces):
    def split(start, end, radii):
        count = pieces if radii[0] != radii[1] else 1
        ends = np.linspace(0, 1, count + 1)
        points = start[..., None, :] + ends[:, None] * (end - start)[..., None, :]
        radius = radii[0] + ends * (radii[1] - radii[0])
        return points[..., :-1, :], points[..., 1:, :], np.maximum(radius[:-1], radius[1:])

    pa, pb, rp = split(p0, p1, radii_p)
    qa, qb, rq = split(q0, q1, radii_q)
    pa, pb = pa[..., :, None, :], pb[..., :, None, :]
    qa, qb = qa[..., None, :, :], qb[..., None, :, :]
    s, t = _segment_closest_parameters(pa, pb, qa, qb)
    closest_p = pa + s[..., None] * (pb - pa)
    closest_q = qa + t[..., None] * (qb - qa)
    apart = closest_p - closest_q
    gaps = np.sqrt(_dot(apart, apart)) - rp[:, None] - rq[None, :]
    return gaps.min(axis=(-2, -1))


def capsule_slab(p0, p1, radii, center, axes, half_extents, corner_radius):
    """Gap between a tapered capsule and a rounded box, exact to ~1e-10.

    distance(p(t), core box) - r(t) is convex in t (a convex distance minus a linear
    radius), so a golden-section search over t finds its minimum. The axis p(t) is linear
    in t in the box's own frame too, so it is taken there once, not at every step.
    """
    core_half = half_extents - corner_radius
    lo = np.zeros(p0.shape[:-1])
    hi = np.ones(p0.shape[:-1])
    start = np.einsum("...ij,...j->...i", axes, p0 - center)
    along = np.einsum("...ij,...j->...i", axes, p1 - p0)

    def gap(t):
        outside = np.maximum(np.abs(start + t[..., None] * along) - core_half, 0)
        return np.sqrt(_dot(outside, outside)) - (radii[0] + t * (radii[1] - radii[0]))

    # golden-section search, one new evaluation a step: the surviving inner point is kept
    ratio = (np.sqrt(5) - 1) / 2
    left, right = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
    gap_left, gap_right = gap(left), gap(right)
    for _ in range(_SEARCH_STEPS):
        go_left = gap_left < gap_right
        hi = np.where(go_left, right, hi)
        lo = np.where(go_left, lo, left)
        new = np.where(go_left, hi - ratio * (hi - lo), lo + ratio * (hi - lo))
        gap_new = gap(new)
        left, right = np.where(go_left, new, right), np.where(go_left, left, new)
        gap_left, gap_right = (np.where(go_left, gap_new, gap_right),
                               np.where(go_left, gap_left, gap_new))
    ends = np.minimum(gap(np.zeros_like(lo)), gap(np.ones_like(lo)))
    return np.minimum(np.minimum(gap(lo), gap(hi)), ends) - corner_radius


def slab_slab(center_a, axes_a, half_a, radius_a, center_b, axes_b, half_b, radius_b):
    """A lower bound on the gap between two rounded boxes: the widest separation of their
    core boxes along the 15 separating axes, less both corner radii."""
    core_a, core_b = half_a - radius_a, half_b - radius_b
    candidates = [axes_a[..., i, :] for i in range(3)] + [axes_b[..., i, :] for i in range(3)]
    for i, j in itertools.product(range(3), range(3)):
        cross = np.cross(axes_a[..., i, :], axes_b[..., j, :])
        norm = np.linalg.norm(cross, axis=-1, keepdims=True)
        candidates.append(np.where(norm > 1e-9, cross / np.maximum(norm, 1e-300), 0.0))
    offset = center_b - center_a
    best = np.full(center_a.shape[:-1], -np.inf)
    for axis in candidates:
        reach_a = np.sum(np.abs(np.einsum("...ij,...j->...i", axes_a, axis)) * core_a, axis=-1)
        reach_b = np.sum(np.abs(np.einsum("...ij,...j->...i", axes_b, axis)) * core_b, axis=-1)
        separation = np.abs(np.sum(offset * axis, axis=-1)) - reach_a - reach_b
        usable = np.linalg.norm(axis, axis=-1) > 0.5
        best = np.maximum(best, np.where(usable, separation, -np.inf))
    return best - radius_a - radius_b


def _still_parts(figure):
    """Names of the parts that are where they are in the first frame in every frame."""
    caps, slabs = figure.capsules, figure.slabs
    still = set()
    for k, name in enumerate(caps.names):
        if (caps.starts[:, k] == caps.starts[:1, k]).all() and \
                (caps.ends[:, k] == caps.ends[:1, k]).all():
            still.add(name)
    for k, name in enumerate(slabs.names):
        if (slabs.centers[:, k] == slabs.centers[:1, k]).all() and \
                (slabs.axes[:, k] == slabs.axes[:1, k]).all():
            still.add(name)
    return still


def _first_frame(figure):
    caps, slabs = figure.capsules, figure.slabs
    return replace(figure, capsules=replace(caps, starts=caps.starts[:1], ends=caps.ends[:1]),
                   slabs=replace(slabs, centers=slabs.centers[:1], axes=slabs.axes[:1]))


def _distinct_frames(figure):
    """(the figure at its distinct frames only, each frame's index among them): a pose
    that recurs (every clap of a condition without fluctuation) is measured once."""
    caps, slabs = figure.capsules, figure.slabs
    frames = len(caps.starts)
    rows = np.ascontiguousarray(np.concatenate(
        [a.reshape(frames, -1) for a in (caps.starts, caps.ends, slabs.centers, slabs.axes)],
        axis=1))
    # the same bytes, the same pose (a dict of them: np.unique's row sort is 10x slower)
    seen, keep = {}, []
    index = np.empty(frames, dtype=int)
    for frame, row in enumerate(rows):
        index[frame] = seen.setdefault(row.tobytes(), len(seen))
        if index[frame] == len(keep):
            keep.append(frame)
    pick = lambda a: a[keep]  # noqa: E731
    distinct = replace(figure, capsules=replace(caps, starts=pick(caps.starts),
                                                ends=pick(caps.ends)),
                       slabs=replace(slabs, centers=pick(slabs.centers), axes=pick(slabs.axes)))
    return distinct, index


def part_clearances(figure):
    """Per-frame gap for every pair of parts that do not share a joint: {(a, b): gaps}.
    Each distinct pose is measured once; a pair of parts that both stay still is measured
    in the first frame (the same gap in every frame)."""
    distinct, index = _distinct_frames(figure)
    still = _still_parts(distinct)
    gaps = {**{pair: gap[np.zeros_like(index)] for pair, gap in _pair_clearances(
                _first_frame(distinct), lambda pair: set(pair) <= still).items()},
            **{pair: gap[index] for pair, gap in _pair_clearances(
                distinct, lambda pair: not set(pair) <= still).items()}}
    return {pair: gaps[pair] for pair in _pairs(figure) if pair in gaps}


def _pairs(figure):
    caps, slabs = figure.capsules.names, figure.slabs.names
    return ([pair for pair in itertools.combinations(caps, 2)]
            + [pair for pair in itertools.product(caps, slabs)]
            + [pair for pair in itertools.combinations(slabs, 2)])


def _pair_clearances(figure, wanted):
    caps, slabs = figure.capsules, figure.slabs
    gaps = {}
    for i, j in itertools.combinations(range(len(caps.names)), 2):
        pair = (caps.names[i], caps.names[j])
        if frozenset(pair) in figure.joined or not wanted(pair):
            continue
        gaps[pair] = capsule_capsule(
            caps.starts[:, i], caps.ends[:, i], (caps.start_radii[i], caps.end_radii[i]),
            caps.starts[:, j], caps.ends[:, j], (caps.start_radii[j], caps.end_radii[j]),
        )
    for i, k in itertools.product(range(len(caps.names)), range(len(slabs.names))):
        pair = (caps.names[i], slabs.names[k])
        if frozenset(pair) in figure.joined or not wanted(pair):
            continue
        gaps[pair] = capsule_slab(
            caps.starts[:, i], caps.ends[:, i], (caps.start_radii[i], caps.end_radii[i]),
            slabs.centers[:, k], slabs.axes[:, k], slabs.half_extents[k], slabs.corner_radii[k],
        )
    for k, m in itertools.combinations(range(len(slabs.names)), 2):
        pair = (slabs.names[k], slabs.names[m])
        if frozenset(pair) in figure.joined or not wanted(pair):
            continue
        gaps[pair] = slab_slab(
            slabs.centers[:, k], slabs.axes[:, k], slabs.half_extents[k], slabs.corner_radii[k],
            slabs.centers[:, m], slabs.axes[:, m], slabs.half_extents[m], slabs.corner_radii[m],
        )
    return gaps

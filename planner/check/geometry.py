"""Distance geometry of the checker: segments, capsules against boxes and cylinders, points
against polylines, and the signed distance of every checked pair at every sample.

* capsule-capsule: exact, the minimum of the convex quadratic ``|p(s) - p'(u)|^2`` over
  ``[0, 1]^2`` (interior stationary point or the minimiser on one of the four edges);
* capsule-box and capsule-cylinder (pots): exact to < 1e-9 m, by golden-section search of
  ``min_s sd(p(s))`` over the capsule's segment, where ``sd`` is the closed-form signed
  distance of a point to the box / finite cylinder; ``sd`` is convex (the shape is convex), so
  its restriction to a segment is unimodal. Samples whose lower bound
  ``sd(mid) - half_length`` cannot beat the running minimum or the clearance are skipped;
* link 6 (the flange disc, a cylinder) is bounded by its enclosing sphere (radius
  ``sqrt(r^2 + (thickness/2)^2)``), a zero-length capsule: **conservative** (up to 16 mm along
  the flange axis, 1.1 mm radially), so a clearance violation on a ``link_6`` pair may be a
  false alarm; none is ever missed.

Nothing here uses ``robot.collision`` or fcl (the tests compare against them).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from planner.check.fk import apply, fk_batch
from planner.check.scene import Shape, ValidationScene
from robot import irb120
from robot.lagrangian import dh_T_link_frames

__all__ = [
    "EXCLUDED_SELF_PAIRS",
    "segment_distance",
    "sd_box",
    "sd_cylinder",
    "capsule_shape_distance",
    "point_polyline_distance",
    "capsules_of",
    "moving_capsules",
    "clearances",
]

#: Pairs of the SRDF list left out: the conservative capsules of links 2 and 4 overlap over the
#: whole ``q3 >= 0`` half of the range (the calibration pose included) where the arm is free.
EXCLUDED_SELF_PAIRS: frozenset[tuple[str, str]] = frozenset({("link_2", "link_4")})


def _clip01(x: np.ndarray) -> np.ndarray:
    return np.clip(x, 0.0, 1.0)


def segment_distance(p0: np.ndarray, p1: np.ndarray, r0: np.ndarray, r1: np.ndarray) -> np.ndarray:
    """Distance between segments ``[p0, p1]`` and ``[r0, r1]`` (each (N, 3)), row by row.

    Minimises the convex quadratic ``f(s, u) = |p0 + s d - r0 - u e|^2`` over ``[0, 1]^2``:
    the minimum is the unconstrained stationary point when it lies inside, else on an edge,
    where it is a clamped 1-D minimiser (``s = 0``: ``u = clip(e.w / e.e)`` etc. with
    ``w = p0 - r0``). All five candidates are evaluated and the least kept, so degenerate
    (zero-length or parallel) segments need no special case.
    """
    d, e, w = p1 - p0, r1 - r0, p0 - r0
    dd = np.einsum("ij,ij->i", d, d)
    ee = np.einsum("ij,ij->i", e, e)
    de = np.einsum("ij,ij->i", d, e)
    dw = np.einsum("ij,ij->i", d, w)
    ew = np.einsum("ij,ij->i", e, w)
    tiny = 1e-18
    safe_dd = np.where(dd > tiny, dd, 1.0)
    safe_ee = np.where(ee > tiny, ee, 1.0)
    det = dd * ee - de * de
    ok = det > 1e-12 * np.maximum(dd * ee, tiny)
    safe_det = np.where(ok, det, 1.0)
    # Stationary point of f: [dd -de; -de ee] [s; u] = [-dw; ew].
    s_in = (de * ew - ee * dw) / safe_det
    u_in = (dd * ew - de * dw) / safe_det
    inside = ok & (s_in >= 0) & (s_in <= 1) & (u_in >= 0) & (u_in <= 1)
    cands = [
        (np.zeros_like(dd), _clip01(np.where(ee > tiny, ew / safe_ee, 0.0))),  # s = 0
        (np.ones_like(dd), _clip01(np.where(ee > tiny, (ew + de) / safe_ee, 0.0))),  # s = 1
        (_clip01(np.where(dd > tiny, -dw / safe_dd, 0.0)), np.zeros_like(dd)),  # u = 0
        (_clip01(np.where(dd > tiny, (de - dw) / safe_dd, 0.0)), np.ones_like(dd)),  # u = 1
    ]
    best = np.full(len(dd), np.inf)
    for s, u in cands:
        v = w + s[:, None] * d - u[:, None] * e
        best = np.minimum(best, np.einsum("ij,ij->i", v, v))
    v = w + s_in[:, None] * d - u_in[:, None] * e
    best = np.where(inside, np.minimum(best, np.einsum("ij,ij->i", v, v)), best)
    return np.sqrt(best)


def sd_box(p: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Signed distance of points (N, 3), in the box frame, to a box of half sizes ``half``."""
    qv = np.abs(p) - half
    outside = np.linalg.norm(np.maximum(qv, 0.0), axis=1)
    inside = np.minimum(qv.max(axis=1), 0.0)
    return outside + inside


def sd_cylinder(p: np.ndarray, radius: float, half_height: float) -> np.ndarray:
    """Signed distance of points (N, 3), in the cylinder frame (axis z, centred), to it."""
    dr = np.hypot(p[:, 0], p[:, 1]) - radius
    dz = np.abs(p[:, 2]) - half_height
    outside = np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
    inside = np.minimum(np.maximum(dr, dz), 0.0)
    return outside + inside


_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def _over_one_face(a: np.ndarray, b: np.ndarray, shape: Shape) -> np.ndarray:
    """Rows whose points ``a`` and ``b`` (shape frame) both lie over the same face of the
    box (``+-x_i >= half_i`` with the other coordinates within the box's extent) or over a
    cylinder's top or bottom disc (``+-z >= h/2``, radius within the disc's)."""
    if shape.kind == "box":
        half = np.asarray(shape.size) / 2
        inside_a, inside_b = np.abs(a) <= half, np.abs(b) <= half
        out = np.zeros(len(a), bool)
        for i in range(3):
            others = np.delete(np.arange(3), i)
            within = inside_a[:, others].all(axis=1) & inside_b[:, others].all(axis=1)
            for sign in (1.0, -1.0):
                out |= within & (sign * a[:, i] >= half[i]) & (sign * b[:, i] >= half[i])
        return out
    radius, hh = shape.size[0], shape.size[1] / 2
    within = (np.hypot(a[:, 0], a[:, 1]) <= radius) & (np.hypot(b[:, 0], b[:, 1]) <= radius)
    up = (a[:, 2] >= hh) & (b[:, 2] >= hh)
    down = (a[:, 2] <= -hh) & (b[:, 2] <= -hh)
    return within & (up | down)


def capsule_shape_distance(
    p0: np.ndarray,
    p1: np.ndarray,
    radius: float,
    shape: Shape,
    iterations: int = 48,
    above: float | None = None,
) -> np.ndarray:
    """Signed distance of capsules (segments ``p0``-``p1`` (N, 3), base frame) to a shape.

    ``min_{s in [0,1]} sd(p0 + s (p1 - p0)) - radius`` by golden-section search; ``sd`` is
    convex, so the search converges to the minimum (bracket ``0.618^iterations`` of the
    segment length; 48 iterations: < 1e-10 m for segments under 1 m).

    ``above``: stop early on the samples proven farther than this [m] and return an upper
    bound for them (still above it). The bracket ``[lo, hi]`` holds the minimiser and
    ``s -> sd(p(s))`` is ``|p1 - p0|``-Lipschitz, so the minimum is at least
    ``min(f1, f2) - (hi - lo) |p1 - p0|``; once that exceeds ``above + radius`` the
    sample's best value so far (an upper bound) is kept.
    """
    T = shape.base_T_shape
    R, o = T[:3, :3], T[:3, 3]
    a = (p0 - o) @ R  # into the shape frame: R^T (p - o), row-wise
    b = (p1 - o) @ R
    if shape.kind == "box":
        half = np.asarray(shape.size) / 2

        def sd(p: np.ndarray) -> np.ndarray:
            return sd_box(p, half)

    else:
        r, hh = shape.size[0], shape.size[1] / 2

        def sd(p: np.ndarray) -> np.ndarray:
            return sd_cylinder(p, r, hh)

    out = np.minimum(sd(a), sd(b))  # the ends; the interior search lowers it below
    active = np.arange(len(a))
    # Closed form where both ends lie over one face: the region over a face (beyond its
    # plane, within its extent) is convex, so it holds the whole segment, and there ``sd``
    # is the (linear) height over the face: its minimum is at an end, already in ``out``.
    flat = _over_one_face(a, b, shape)
    if flat.any():
        keep = ~flat
        active, a, b = active[keep], a[keep], b[keep]
        if len(active) == 0:
            return out - radius
    d = b - a
    length = np.linalg.norm(d, axis=1)
    lo = np.zeros(len(a))
    hi = np.ones(len(a))
    x1 = hi - _GOLDEN * (hi - lo)
    x2 = lo + _GOLDEN * (hi - lo)
    f1 = sd(a + x1[:, None] * d)
    f2 = sd(a + x2[:, None] * d)
    for it in range(iterations):
        if above is not None and it % 6 == 5:
            # Drop the samples whose minimum is proven above ``above`` (see the docstring).
            best = np.minimum(f1, f2)
            done = best - (hi - lo) * length > above + radius
            if done.any():
                out[active[done]] = np.minimum(out[active[done]], best[done])
                keep = ~done
                active, a, d, length = active[keep], a[keep], d[keep], length[keep]
                lo, hi, x1, x2, f1, f2 = lo[keep], hi[keep], x1[keep], x2[keep], f1[keep], f2[keep]
                if len(active) == 0:
                    break
        left = f1 <= f2  # the minimum lies in [lo, x2]
        hi = np.where(left, x2, hi)
        lo = np.where(left, lo, x1)
        nx1 = hi - _GOLDEN * (hi - lo)
        nx2 = lo + _GOLDEN * (hi - lo)
        # Reuse the surviving interior point (golden ratio: it becomes the other probe).
        x1, x2 = np.where(left, nx1, x2), np.where(left, x1, nx2)
        fn = sd(a + np.where(left, x1, x2)[:, None] * d)
        f1, f2 = np.where(left, fn, f2), np.where(left, f1, fn)
    out[active] = np.minimum(out[active], np.minimum(f1, f2))
    return out - radius


def point_polyline_distance(p: np.ndarray, poly: np.ndarray, chunk: int = 2_000_000) -> np.ndarray:
    """Distance of points (n, 2) to a polyline (m, 2): min over its segments, chunked."""
    a, b = poly[:-1], poly[1:]
    if len(a) == 0:
        return np.linalg.norm(p - poly[0], axis=1)
    d = b - a
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    out = np.empty(len(p))
    step = max(1, chunk // len(a))
    for s in range(0, len(p), step):
        w = p[s : s + step, None, :] - a[None]  # (n, m, 2)
        u = np.clip(np.einsum("nmj,mj->nm", w, d) / dd, 0.0, 1.0)
        r = w - u[..., None] * d
        out[s : s + step] = np.sqrt(np.einsum("nmj,nmj->nm", r, r).min(axis=1))
    return out


def moving_capsules(
    frames: np.ndarray, scene: ValidationScene
) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """Segments (base frame) and radii of the arm's capsules at every sample."""
    dh_T_link = dh_T_link_frames()
    out: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}

    def in_dh(i: int, p: tuple[float, float, float] | list[float]) -> np.ndarray:
        # A link-frame point in DH frame i (constant), so each sample needs one transform.
        D = dh_T_link[i]
        return D[:3, :3] @ np.asarray(p, float) + D[:3, 3]

    for i, name in enumerate(irb120.LINK_NAMES[1:6]):
        cap = irb120.LINK_CAPSULES[name]
        out[name] = (
            apply(frames[i], in_dh(i, cap.p0)),
            apply(frames[i], in_dh(i, cap.p1)),
            cap.radius,
        )
    # Link 6's disc (link x from -thickness to 0) inside its enclosing sphere (conservative).
    centre = apply(frames[5], in_dh(5, [-irb120.FLANGE_DISC_THICKNESS / 2, 0.0, 0.0]))
    r6 = math.hypot(irb120.FLANGE_DISC_RADIUS, irb120.FLANGE_DISC_THICKNESS / 2)
    out["link_6"] = (centre, centre, r6)
    b0, b1 = scene.brush.capsule_segment
    out["brush"] = (apply(frames[5], b0), apply(frames[5], b1), scene.brush.radius)
    c0, c1 = scene.brush.bristle_segment
    out["bristles"] = (apply(frames[5], c0), apply(frames[5], c1), scene.brush.bristle_radius)
    base = irb120.LINK_CAPSULES["base"]
    n = frames.shape[1]
    out["base"] = (
        np.broadcast_to(np.array(base.p0, float), (n, 3)),
        np.broadcast_to(np.array(base.p1, float), (n, 3)),
        base.radius,
    )
    return out


def capsules_of(
    q: np.ndarray, scene: ValidationScene, block: int = 4096
) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """:func:`moving_capsules` of :func:`fk_batch` ``(q)``, bit for bit (each sample's
    operations are the same), ``block`` samples at a time: the (6, N, 4, 4) frames (240 MB on
    300k samples) are never held at once."""
    q = np.atleast_2d(np.asarray(q, float))
    n = len(q)
    out: dict[str, tuple[np.ndarray, np.ndarray, float]] = {}
    for a in range(0, n, block):
        part = moving_capsules(fk_batch(q[a : a + block]), scene)
        for name, (p0, p1, r) in part.items():
            if name == "base":
                continue  # fixed: broadcast below
            if name not in out:
                out[name] = (np.empty((n, 3)), np.empty((n, 3)), r)
            out[name][0][a : a + block] = p0
            out[name][1][a : a + block] = p1
    base = irb120.LINK_CAPSULES["base"]
    out["base"] = (
        np.broadcast_to(np.array(base.p0, float), (n, 3)),
        np.broadcast_to(np.array(base.p1, float), (n, 3)),
        base.radius,
    )
    return out


def _in_front_of_canvas(shape: Shape, base_T_canvas: np.ndarray) -> bool:
    """Whether part of the box ``shape`` lies at canvas z > 0 (in front of the paper)."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    T = shape.base_T_shape
    corners = T[:3, 3] + (signs * np.asarray(shape.size[:3]) / 2) @ T[:3, :3].T
    return bool(((corners - base_T_canvas[:3, 3]) @ base_T_canvas[:3, 2]).max() > 1e-9)


#: Samples per block of the clearance broadphase (:func:`clearances`).
BLOCK = 64


def _blocks(p0: np.ndarray, p1: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """Per block of :data:`BLOCK` consecutive samples, a ball holding every one of its
    capsules: centre (nb, 3) = the mean of the segment midpoints, radius (nb,) =
    ``max_k (|mid_k - c| + half_k) + r`` (a point of capsule k is within ``half_k + r`` of
    its midpoint). The last block is padded by repeating the last sample."""
    n = len(p0)
    nb = -(-n // BLOCK)
    pad = nb * BLOCK - n
    mid = (p0 + p1) / 2
    half = np.linalg.norm(p1 - p0, axis=1) / 2
    if pad:
        mid = np.concatenate([mid, np.repeat(mid[-1:], pad, axis=0)])
        half = np.concatenate([half, np.repeat(half[-1:], pad)])
    mid = mid.reshape(nb, BLOCK, 3)
    c = mid.mean(axis=1)
    reach = np.linalg.norm(mid - c[:, None], axis=2) + half.reshape(nb, BLOCK)
    return c, reach.max(axis=1) + r


def _shape_sd(shape: Shape, p: np.ndarray) -> np.ndarray:
    """Signed distance of base-frame points (N, 3) to ``shape``."""
    T = shape.base_T_shape
    local = (p - T[:3, 3]) @ T[:3, :3]
    if shape.kind == "box":
        return sd_box(local, np.asarray(shape.size) / 2)
    return sd_cylinder(local, shape.size[0], shape.size[1] / 2)


def _samples(near: np.ndarray, n: int) -> np.ndarray:
    """Sample indices (< n) of the blocks ``near`` (indices of blocks)."""
    idx = (near[:, None] * BLOCK + np.arange(BLOCK)).ravel()
    return idx[idx < n]


def _pair_distances(
    pairs: list[tuple[tuple[str, str], np.ndarray, Callable[[np.ndarray, float], np.ndarray]]],
    threshold: float,
    n: int,
) -> tuple[list[tuple[str, str]], list[np.ndarray]]:
    """:func:`clearances`' distances of each pair ``(names, lower bound per block, exact)``
    over ``n`` samples: exact in the blocks whose bound reaches ``threshold``, the block's
    bound elsewhere."""
    names: list[tuple[str, str]] = []
    dists: list[np.ndarray] = []
    for name, lb, fn in pairs:
        d = np.repeat(lb, BLOCK)[:n]
        idx = _samples(np.flatnonzero(lb <= threshold), n)
        if len(idx):
            d[idx] = fn(idx, threshold)
        names.append(name)
        dists.append(d)
    return names, dists


def clearances(
    frames: np.ndarray | None,
    scene: ValidationScene,
    clearance: float,
    caps: dict[str, tuple[np.ndarray, np.ndarray, float]] | None = None,
) -> tuple[list[tuple[str, str]], list[np.ndarray]]:
    """Signed distances of every checked pair at every sample [m].

    Pairs: the SRDF self pairs (less :data:`EXCLUDED_SELF_PAIRS`), the brush against links
    base..4, links 1..6 and the brush against every shape, the base against every shape but
    the table it stands on, the free bristles against every obstacle box in front of the
    painted surface (not the canvas, table and pots they touch).

    Distances are exact only where they could matter: at or below the threshold
    ``max(clearance, U)``, ``U`` an upper bound on the least distance of any pair (the
    distance of one sample per block from its segment midpoints); elsewhere the value is a
    bound above the threshold (so never a violation, nor the least distance). Broadphase:
    per block of :data:`BLOCK` samples each body's capsules lie in one ball (:func:`_blocks`);
    a block whose balls are farther apart than the threshold (capsule-capsule: centre
    distance less both radii; capsule-shape: the shape's signed distance of the centre less
    the radius, ``sd`` being 1-Lipschitz) gets that lower bound. Within the other blocks,
    capsule-capsule distances are exact; a capsule-shape sample is bounded by its midpoint
    (``sd(mid) - half - r <= d <= sd(mid) - r``) and solved exactly
    (:func:`capsule_shape_distance`, stopping once proven above the threshold) where the
    lower bound reaches it. ``caps``: :func:`moving_capsules` of ``frames`` when known (e.g.
    from :func:`capsules_of`; ``frames`` is not read then).
    """
    if caps is None:
        assert frames is not None, "clearances needs the frames or their capsules"
        caps = moving_capsules(frames, scene)
    n = len(caps["brush"][0])
    first = np.arange(0, n, BLOCK)  # one sample per block, for the upper bound U
    balls = {body: _blocks(*caps[body]) for body in caps}
    # (names, lower bound per block, distances at some samples given the threshold)
    pairs: list[tuple[tuple[str, str], np.ndarray, Callable[[np.ndarray, float], np.ndarray]]]
    pairs = []
    upper = math.inf
    self_pairs = [p for p in irb120.SELF_COLLISION_PAIRS if p not in EXCLUDED_SELF_PAIRS]
    self_pairs += [(link, "brush") for link in irb120.TOOL_COLLISION_LINKS]
    for a, b in self_pairs:
        pa0, pa1, ra = caps[a]
        pb0, pb1, rb = caps[b]
        (ca, Ra), (cb, Rb) = balls[a], balls[b]
        lb = np.linalg.norm(ca - cb, axis=1) - Ra - Rb
        mid_gap = np.linalg.norm((pa0 + pa1)[first] / 2 - (pb0 + pb1)[first] / 2, axis=1)
        upper = min(upper, float((mid_gap - ra - rb).min(initial=math.inf)))

        def exact(idx: np.ndarray, threshold: float, a: str = a, b: str = b) -> np.ndarray:
            pa0, pa1, ra = caps[a]
            pb0, pb1, rb = caps[b]
            return segment_distance(pa0[idx], pa1[idx], pb0[idx], pb1[idx]) - ra - rb

        pairs.append(((a, b), lb, exact))
    bodies = ("link_1", "link_2", "link_3", "link_4", "link_5", "link_6", "brush", "base")
    for body in (*bodies, "bristles"):
        p0, p1, r = caps[body]
        c, R = balls[body]
        for shape in scene.shapes:
            if body == "base" and shape.name == "table":
                continue
            # The bristles paint the canvas and dip into the pots: checked against boxes only.
            # A box wholly behind the painted surface (an easel's board) they never reach.
            if body == "bristles" and (
                shape.kind != "box"
                or shape.name in ("table", "canvas")
                or not _in_front_of_canvas(shape, scene.base_T_canvas)
            ):
                continue
            lb = _shape_sd(shape, c) - R
            ub = _shape_sd(shape, (p0[first] + p1[first]) / 2) - r  # one sample a block
            upper = min(upper, float(ub.min(initial=math.inf)))

            def exact_shape(
                idx: np.ndarray,
                threshold: float,
                p0: np.ndarray = p0,
                p1: np.ndarray = p1,
                r: float = r,
                shape: Shape = shape,
            ) -> np.ndarray:
                a, b = p0[idx], p1[idx]
                sd_mid = _shape_sd(shape, (a + b) / 2)
                d = sd_mid - r  # a point of the segment: an upper bound on the distance
                half = np.linalg.norm(b - a, axis=1) / 2
                near = np.flatnonzero(sd_mid - half - r <= threshold)  # sd is 1-Lipschitz
                if len(near):
                    d[near] = capsule_shape_distance(
                        np.ascontiguousarray(a[near]),
                        np.ascontiguousarray(b[near]),
                        r,
                        shape,
                        above=threshold,
                    )
                return d

            pairs.append(((body, shape.name), lb, exact_shape))
    return _pair_distances(pairs, max(clearance, upper) + 1e-9, n)

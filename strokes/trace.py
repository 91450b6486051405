r"""Raster to polylines: skeleton graph tracing and region contours, in pixel units.

Points are returned as (N, 2) arrays of (u, v) = (column, row) in pixels, y down.

Skeleton tracing treats skeleton pixels as graph nodes joined to their 8-neighbours
(a diagonal link is dropped when an orthogonal two-step path joins the same pixels, so a
staircase is a chain, not a ladder of triangles). Pixels of degree > 2 are junctions;
removing them leaves simple paths and cycles, traced all at once by one depth-first
search from a virtual root linked to one end of each piece. Each piece then reaches out
to the junction pixels it touches, so pieces meet at junctions and
:func:`strokes.geometry.merge` can link them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse import csgraph
from skimage import measure, morphology

__all__ = ["skeleton_polylines", "trace_skeleton", "contour_polylines"]

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


def _edges(mask: Mask) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Index pairs of 8-connected skeleton pixels, without redundant diagonals."""
    h, w = mask.shape
    idx = np.arange(h * w).reshape(h, w)
    pad = np.pad(mask, 1)
    m = pad[1:-1, 1:-1]

    def sh(dr: int, dc: int) -> Mask:
        return pad[1 + dr : 1 + dr + h, 1 + dc : 1 + dc + w]

    rows: list[NDArray[np.int64]] = []
    cols: list[NDArray[np.int64]] = []
    # right, down
    for dr, dc, extra in (
        (0, 1, None),
        (1, 0, None),
        (1, 1, (sh(0, 1) | sh(1, 0))),
        (1, -1, (sh(0, -1) | sh(1, 0))),
    ):
        ok = m & sh(dr, dc)
        if extra is not None:
            ok &= ~extra
        r, c = np.nonzero(ok)
        rows.append(idx[r, c])
        cols.append(idx[r + dr, c + dc])
    return np.concatenate(rows), np.concatenate(cols)


def trace_skeleton(skeleton: Mask, spur_length: float = 0.0) -> list[Array]:
    """Trace a one-pixel-wide skeleton into polylines (u, v) [px].

    Args:
        skeleton: (H, W) boolean skeleton.
        spur_length: drop pieces with a free end that are shorter than this [px] and
            touch a junction (skeleton spurs).
    """
    mask = np.asarray(skeleton, dtype=bool)
    h, w = mask.shape
    a, b = _edges(mask)
    n = h * w
    if a.size == 0:
        return []
    deg = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    junction = deg > 2
    keep = ~junction[a] & ~junction[b]
    # compact numbering of non-junction skeleton pixels
    nodes = np.flatnonzero(mask.ravel() & ~junction & (deg > 0))
    if nodes.size == 0:
        return []
    local = np.full(n, -1, dtype=np.int64)
    local[nodes] = np.arange(nodes.size)
    la, lb = local[a[keep]], local[b[keep]]
    m = nodes.size
    graph = sparse.coo_matrix((np.ones(la.size), (la, lb)), shape=(m, m)).tocsr()
    graph = graph + graph.T
    ncomp, labels = csgraph.connected_components(graph, directed=False)
    rdeg = np.asarray((graph > 0).sum(axis=1)).ravel()
    # one start node per component: an end (degree <= 1) if any, else any node (cycle)
    order = np.lexsort((rdeg > 1, labels))
    first = np.ones(order.size, dtype=bool)
    first[1:] = labels[order][1:] != labels[order][:-1]
    starts = order[first]
    root = m
    ext = sparse.bmat(
        [
            [
                graph,
                sparse.csr_matrix(
                    (np.ones(starts.size), (starts, np.zeros_like(starts))), shape=(m, 1)
                ),
            ],
            [None, sparse.csr_matrix((1, 1))],
        ]
    ).tocsr()
    ext = ext + ext.T
    visit = csgraph.depth_first_order(ext, root, directed=False, return_predecessors=False)
    visit = np.asarray(visit)[1:]
    comp = labels[visit]
    breaks = np.flatnonzero(np.diff(comp)) + 1
    pieces = np.split(visit, breaks)
    # junction neighbours of every non-junction pixel (at most 8)
    jmask = junction.reshape(h, w)
    jr, jc = np.nonzero(jmask)
    junction_px = set((jr * w + jc).tolist())
    rows_all, cols_all = np.divmod(nodes, w)
    out: list[Array] = []
    for piece in pieces:
        px = nodes[piece]
        pr, pc = rows_all[piece], cols_all[piece]
        cyc = piece.size > 2 and rdeg[piece[0]] == 2 and rdeg[piece[-1]] == 2
        pts = np.column_stack([pc, pr]).astype(np.float64)
        if cyc:
            pts = np.vstack([pts, pts[:1]])
            out.append(pts)
            continue
        heads: list[NDArray[np.float64] | None] = []
        for end in (px[0], px[-1]):
            er, ec = divmod(int(end), w)
            best = None
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    q = (er + dr) * w + (ec + dc)
                    if (dr or dc) and 0 <= er + dr < h and 0 <= ec + dc < w and q in junction_px:
                        if best is None or abs(dr) + abs(dc) < best[0]:
                            best = (abs(dr) + abs(dc), np.array([ec + dc, er + dr], dtype=float))
            heads.append(None if best is None else best[1])
        free_ends = sum(hd is None for hd in heads)
        length = float(np.sum(np.hypot(*np.diff(pts, axis=0).T))) if len(pts) > 1 else 0.0
        if spur_length > 0 and free_ends == 1 and length < spur_length:
            continue
        if heads[0] is not None:
            pts = np.vstack([heads[0], pts])
        if heads[1] is not None:
            pts = np.vstack([pts, heads[1]])
        if len(pts) >= 2:
            out.append(pts)
    return out


def skeleton_polylines(mask: Mask, spur_length: float = 0.0) -> list[Array]:
    """Skeletonise a boolean mask (:func:`skimage.morphology.skeletonize`) and trace it."""
    if not mask.any():
        return []
    skel = morphology.skeletonize(mask)
    return trace_skeleton(skel, spur_length=spur_length)


def contour_polylines(mask: Mask) -> list[Array]:
    """Closed boundaries of the regions of ``mask`` (outer boundaries and holes) [px],
    from marching squares at level 0.5 on the mask padded with background."""
    if not mask.any():
        return []
    padded = np.pad(mask.astype(np.float32), 1)
    contours = measure.find_contours(padded, 0.5)
    out = []
    for c in contours:
        pts = np.column_stack([c[:, 1] - 1.0, c[:, 0] - 1.0])
        if len(pts) >= 3:
            if np.hypot(*(pts[-1] - pts[0])) > 1e-9:
                pts = np.vstack([pts, pts[:1]])
            out.append(pts)
    return out

"""Speed limits by where the brush is: the zones of the continuous timing.

The TCP speed limit at a path point follows from the kind of the plan segment it belongs to
and the brush tip's height (:func:`canvas_height`; on a dip, the height above the pot's
paint): ``tcp_speed`` painting; ``contact_speed`` on a dip in the paint and in the
``contact_zone`` above its surface; ``press_speed`` below the paper off the stroke and
anywhere else in the ``contact_zone`` above it; none in free air. Sinking through the
contact zone toward the paper (the landing), the speed along the canvas normal is at most
``contact_speed``. The rules and their reasons: ``docs/retime.md``.

Each rule is written once and applied to the two places it enters the problem: the grid's
speed cap per knot interval (:func:`interval_caps`, from the waypoints) and the TCP speed
bound ``x <= sd_max^2`` per gridpoint (:func:`gridpoint_xmax`, from the exact kinematics).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.retime.settings import RetimeSettings
from planner.settings import PlanSettings
from planner.types import JointPlan
from robot.cell import Cell
from robot.surface import heights_above

__all__ = [
    "FREE",
    "STROKE_KINDS",
    "ZONE_TOL",
    "PlanZones",
    "canvas_height",
    "gridpoint_xmax",
    "interval_caps",
    "landing",
    "level_crossings",
    "zone_speed",
]

#: Kinds whose samples may carry a stroke index (the brush on or near the paper).
STROKE_KINDS = ("paint", "approach", "retreat")
#: Heights [m] this far above the contact zone still count as in it (its top waypoint).
ZONE_TOL = 1e-5
#: Speed bound [m/s] standing for "no TCP limit" (a finite x bound keeps the LPs finite).
FREE = 1e3


def canvas_height(cell: Cell, p: np.ndarray) -> np.ndarray:
    """Height [m] of points ``p`` (n, 3) or (3,), base frame, above the painted surface of
    ``cell`` along the canvas normal (its calibrated height map, else the plane; negative
    below the paper): :func:`robot.surface.heights_above`."""
    return heights_above(cell.base_T_canvas, cell.surface, p)


@dataclass(frozen=True)
class PlanZones:
    """What the zone rules read of a plan, computed once per plan.

    Attributes:
        cell: the plan's cell (the canvas surface, :func:`canvas_height`).
        base_T_canvas: the canvas frame (4, 4), base frame (read once: the cell computes it).
        normal: the canvas normal (3,), base frame.
        kinds: the kind of each plan segment (n_segments,).
        dip_low: per plan segment, the base z [m] of a dip's lower end, NaN for other kinds.
        dip_depth: how deep the brush dips below a pot's rim [m] (the paint surface is
            that far above a dip's lowest end).
    """

    cell: Cell
    base_T_canvas: np.ndarray
    normal: np.ndarray
    kinds: np.ndarray
    dip_low: np.ndarray
    dip_depth: float

    @classmethod
    def of(cls, plan: JointPlan) -> PlanZones:
        """The zones of ``plan``."""
        ps = plan.settings  # a dict in plans pickled by older trees (benchmark caches)
        default = PlanSettings().dip_depth
        depth = float(ps.get("dip_depth", default) if isinstance(ps, dict) else ps.dip_depth)
        lows = np.array(
            [min(float(g.tcp[0, 2]), float(g.tcp[-1, 2])) if g.kind == "dip" else np.nan
             for g in plan.segments]
        )  # fmt: skip
        kinds = np.array([s.kind for s in plan.segments])
        T = plan.cell.base_T_canvas
        return cls(plan.cell, T, T[:3, 2], kinds, lows, depth)

    def canvas_heights(self, p: np.ndarray) -> np.ndarray:
        """:func:`canvas_height` of ``p`` (n, 3) on the plan's cell [m]."""
        return heights_above(self.base_T_canvas, self.cell.surface, p)

    def heights(self, p: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """Tip height [m] of TCP points ``p`` (n, 3), base frame, belonging to plan segments
        ``owner`` (n,): above the canvas, or, on a dip, above the pot's paint surface
        (``dip_depth`` above the dip's lowest end; the planner dips along base z)."""
        h = self.canvas_heights(p)
        low = self.dip_low[owner]
        dip = ~np.isnan(low)
        h[dip] = p[dip, 2] - low[dip] - self.dip_depth
        return h


def zone_speed(kind: np.ndarray, height: np.ndarray, settings: RetimeSettings) -> np.ndarray:
    """TCP speed limit [m/s] by segment kind and tip height [m] (:meth:`PlanZones.heights`),
    elementwise (module docstring; :data:`FREE` where there is none)."""
    # The zones' ends (the paper, the zone's top) are gridpoints (level_crossings) and
    # belong to the slower side to within 10 um: otherwise the grid interval across an
    # end would be limited at one end only, and the speed between would exceed it.
    zone = height < settings.contact_zone + ZONE_TOL
    v = np.where(zone, settings.press_speed, FREE)
    v = np.where(kind == "dip", np.where(zone, settings.contact_speed, FREE), v)
    return np.where(kind == "paint", settings.tcp_speed, v)


def landing(
    kind: np.ndarray, height: np.ndarray, rise: np.ndarray, settings: RetimeSettings
) -> np.ndarray:
    """Where the landing rule holds, elementwise: off paint and dips, in the
    ``contact_zone`` above the paper, moving toward it (``rise``: the motion along the
    canvas normal, < 0)."""
    zone = (height >= -ZONE_TOL) & (height < settings.contact_zone + ZONE_TOL)
    return zone & (rise < 0.0) & (kind != "paint") & (kind != "dip")


def interval_caps(
    zones: PlanZones,
    chord: np.ndarray,
    dk: np.ndarray,
    kind: np.ndarray,
    h0: np.ndarray,
    h1: np.ndarray,
    settings: RetimeSettings,
) -> np.ndarray:
    """The grid's path speed cap [1/s] per knot interval (not a constraint: the grid rule's
    speed estimate): the zone speed at its two ends over the TCP chord per unit ``s``,
    ``v / (|chord| / ds)``, and where either end lands ``contact_speed`` over the chord's
    rate along the normal.

    ``chord`` (n, 3): TCP chord of each interval, base frame; ``dk`` (n,) its length in
    ``s`` [rad]; ``kind`` its segment kind; ``h0``, ``h1`` the tip heights at its ends.
    """
    v = np.minimum(zone_speed(kind, h0, settings), zone_speed(kind, h1, settings))
    rate = np.linalg.norm(chord, axis=1) / np.maximum(dk, 1e-300)
    cap = v / np.maximum(rate, 1e-12)
    rise = chord @ zones.normal
    land = landing(kind, h0, rise, settings) | landing(kind, h1, rise, settings)
    rate_n = np.abs(rise) / np.maximum(dk, 1e-300)
    return np.where(land, np.minimum(cap, settings.contact_speed / np.maximum(rate_n, 1e-12)), cap)


def gridpoint_xmax(
    zones: PlanZones,
    ps: np.ndarray,
    sides: tuple[tuple[np.ndarray, np.ndarray], ...],
    settings: RetimeSettings,
) -> np.ndarray:
    """The TCP speed bound ``x = sd^2 <= x_max`` per gridpoint [1/s^2]: the lower zone
    speed of the segments on either side, ``v^2 / ||p'||^2``, and where either side lands
    ``contact_speed^2 / (n . p')^2``. ``ps`` (n, 3): ``p' = dp/ds`` [m/rad]; ``sides``:
    (kinds, tip heights) of the segment on each side of each gridpoint."""
    v = np.minimum(*(zone_speed(k, h, settings) for k, h in sides))
    x_max = v**2 / np.maximum(np.einsum("ij,ij->i", ps, ps), 1e-300)
    rise = ps @ zones.normal
    land = np.zeros(len(ps), dtype=bool)
    for kind, height in sides:
        land |= landing(kind, height, rise, settings)
    bound = settings.contact_speed**2 / np.maximum(rise**2, 1e-300)
    return np.where(land, np.minimum(x_max, bound), x_max)


def level_crossings(
    k0: np.ndarray,
    k1: np.ndarray,
    h0: np.ndarray,
    h1: np.ndarray,
    piece: np.ndarray,
    levels: tuple[float, ...],
) -> tuple[np.ndarray, np.ndarray]:
    """Path positions ``s`` where the tip height crosses one of ``levels`` [m], from the
    knots ``k0``, ``k1`` and the heights ``h0``, ``h1`` at the two ends of each knot
    interval (linear in ``s`` between: the planner's vertical moves are straight); the
    intervals belong to pieces ``piece`` (non-decreasing). Returns ``(s, piece of each)``,
    piece by piece, each piece's level by level in path order."""
    s, p, lev = [], [], []
    for n, level in enumerate(levels):
        d0, d1 = h0 - level, h1 - level
        cross = np.flatnonzero(d0 * d1 < 0.0)
        f = d0[cross] / (d0[cross] - d1[cross])
        s.append(k0[cross] + f * (k1[cross] - k0[cross]))
        p.append(piece[cross])
        lev.append(np.full(len(cross), n))
    pieces = np.concatenate(p)
    order = np.lexsort((np.concatenate(lev), pieces))
    return np.concatenate(s)[order], pieces[order]

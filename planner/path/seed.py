"""Start configurations from the closed-form IK: the branch, spin and tilt a stroke uses.

The tool axis may lean anywhere inside the tilt cone about the canvas normal and spin
freely about itself: both are decision variables of the start. For the first pose of a
stroke every IK solution (all branches, axis-6 turns, a ring of spins about the tool axis)
is a candidate, first with the brush upright, then (only if no upright start exists, so
that strokes that can be painted upright stay upright) with the axis tilted by each of
:data:`TILT_FRACTIONS` of the cone in :data:`LEAN_DIRECTIONS` directions: a Descartes-style
search over spin x tilt x branch. A candidate is kept only if, following the stroke's poses
with the closed-form IK nearest to the previous solution, the branch stays continuous (no
joint jumps more than ``MAX_JUMP`` between samples: no elbow or wrist flip inside the
stroke) and every sample keeps the :class:`robot.reach.Margins` (joint range, wrist,
clearance plus the dampers' buffer, so the tracker's first step is free). Among those, the
least joint motion from the previous configuration wins, with a penalty near the limits and
near q5 = 0. :meth:`Seeder.explain` says what blocks a start no candidate survives.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from robot.collision import CollisionModel
from robot.ik import ToolIK, ik_flange_all
from robot.model import RobotModel
from robot.reach import Margins

#: Spins tried about the tool axis [rad] (spin is free while painting).
SPINS = np.deg2rad(np.arange(-180.0, 180.0, 20.0))
#: Largest joint change between consecutive sampled poses that still counts as continuous.
MAX_JUMP = 0.5
#: Tilts tried when no upright start exists, as fractions of the tilt tolerance. The
#: tracker holds the axis near its target, not on it, so the largest stays inside the cone.
TILT_FRACTIONS = (0.5, 0.98)
#: Lean directions (azimuths about the cone axis) tried at each tilt.
LEAN_DIRECTIONS = 8


def spun_pose(base_T_tcp: np.ndarray, spin: float) -> np.ndarray:
    """``base_T_tcp`` turned by ``spin`` about its own z axis."""
    c, s = np.cos(spin), np.sin(spin)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    T = base_T_tcp.copy()
    T[:3, :3] = base_T_tcp[:3, :3] @ Rz
    return T


def tool_pose(position: np.ndarray, axis: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """A TCP pose at ``position`` with z along ``axis`` and x as close to ``reference``."""
    z = axis / np.linalg.norm(axis)
    x = reference - (reference @ z) * z
    if np.linalg.norm(x) < 1e-9:
        x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = position
    return T


def radial(position: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """The horizontal direction from the base's z axis (axis 1) to ``position`` (base
    frame), or ``fallback`` on that axis: the reference the ring of spins is measured from.

    Axis 1 turns the arm about the base z axis, so with the spin measured from this
    direction a spin of the ring keeps axis 6 where it is from one stroke's start to the
    next (an upright brush over a level canvas: exactly, ``q6 = const + spin``) instead
    of turning it back by the stroke's axis-1 travel; measured from a fixed direction,
    axis 6 was the slowest joint of half the hops between strokes of a colour painting.
    """
    r = np.array([position[0], position[1], 0.0])
    n = float(np.linalg.norm(r))
    return r / n if n > 1e-6 else fallback


def _poses_along(positions: Sequence[np.ndarray], orientation: np.ndarray) -> list[np.ndarray]:
    """Poses with the rotation of ``orientation`` (4x4) at each of ``positions``."""
    out = []
    for p in positions:
        T = orientation.copy()
        T[:3, 3] = p
        out.append(T)
    return out


def tilted_axis(axis: np.ndarray, reference: np.ndarray, tilt: float, lean: float) -> np.ndarray:
    """``axis`` tilted by ``tilt`` [rad] toward the direction at azimuth ``lean`` [rad] from
    ``reference`` (projected normal to ``axis``): ``a cos t + (x cos l + y sin l) sin t``."""
    R = tool_pose(np.zeros(3), axis, reference)[:3, :3]
    x, y, z = R[:, 0], R[:, 1], R[:, 2]
    return z * np.cos(tilt) + (x * np.cos(lean) + y * np.sin(lean)) * np.sin(tilt)


def iter_cone_levels(
    axis: np.ndarray, reference: np.ndarray, tilt_tolerance: float
) -> Iterator[list[tuple[float, float, np.ndarray]]]:
    """:func:`cone_levels` one level at a time (a search that stops at the upright level
    computes no tilted axis)."""
    a = axis / np.linalg.norm(axis)
    yield [(0.0, 0.0, a)]
    for f in TILT_FRACTIONS:
        t = f * tilt_tolerance
        if t <= 0.0:
            continue
        leans = 2 * np.pi * np.arange(LEAN_DIRECTIONS) / LEAN_DIRECTIONS
        yield [(t, float(lean), tilted_axis(a, reference, t, lean)) for lean in leans]


def cone_levels(
    axis: np.ndarray, reference: np.ndarray, tilt_tolerance: float
) -> list[list[tuple[float, float, np.ndarray]]]:
    """The tool axes of the search, level by level: ``[(tilt, lean, axis), ...]`` upright
    first, then :data:`LEAN_DIRECTIONS` axes at each of :data:`TILT_FRACTIONS`."""
    return list(iter_cone_levels(axis, reference, tilt_tolerance))


#: A start candidate: (cost, path index, configuration, spin, key) (:meth:`Seeder._scored`).
_Candidate = tuple[float, int, np.ndarray, float, tuple[int, int]]


@dataclass(frozen=True)
class Start:
    """A start the search accepted: configuration, spin [rad], tool axis and its tilt
    [rad] and lean azimuth [rad] (from the canvas x axis, about the cone axis)."""

    q: np.ndarray
    spin: float
    axis: np.ndarray
    tilt: float = 0.0
    lean: float = 0.0


class Seeder:
    """Pick the closed-form IK branch, spin and tilt a Cartesian path is followed with."""

    def __init__(
        self,
        robot: RobotModel,
        collision: CollisionModel,
        margins: Margins,
        tilt_tolerance: float = 0.0,
    ) -> None:
        self.robot = robot
        self.collision = collision
        self.ik = ToolIK(robot.brush.flange_T_tcp)
        self.margins = margins
        self.lo, self.hi = margins.joint_range(robot)
        self.min_sin_q5 = margins.min_sin_q5
        self.safe_distance = margins.safe_distance
        self.tilt_tolerance = tilt_tolerance

    def _ok(self, q: np.ndarray, check_collision: bool) -> bool:
        if np.any(q < self.lo) or np.any(q > self.hi) or abs(np.sin(q[4])) < self.min_sin_q5:
            return False
        if check_collision:
            return float(self.collision.query(q).distance.min()) >= self.safe_distance
        return True

    def follow_prefix(
        self, q0: np.ndarray, poses: Sequence[np.ndarray], spin: float, check_collision: bool
    ) -> np.ndarray:
        """``q0`` and the closed-form IK along ``poses`` (each turned by ``spin``) nearest to
        the previous solution, up to the first pose that breaks a rule (a jump over
        ``MAX_JUMP``, the margins, and the safe distance if ``check_collision``)."""
        q = q0
        out = [q0]
        for T in poses:
            sols = self.ik.solve(spun_pose(T, spin), q)
            if len(sols) == 0:
                break
            nxt = sols[0]
            if float(np.abs(nxt - q).max()) > MAX_JUMP or not self._ok(nxt, check_collision):
                break
            q = nxt
            out.append(q)
        return np.array(out)

    def _brush_clear(self, poses: Sequence[np.ndarray]) -> int:
        """How many of the TCP ``poses``, from the first, keep the brush the safe distance
        from the cell (:meth:`robot.collision.CollisionModel.brush_clearance`)."""
        for k, T in enumerate(poses):
            if self.collision.brush_clearance(T @ self.ik.tcp_T_flange) < self.safe_distance:
                return k
        return len(poses)

    def _clear(self, qs: np.ndarray) -> int:
        """How many of the configurations ``qs``, from the first, keep the safe distance."""
        # The same count as querying each, with fewer exact queries (lever-arm bounds).
        return self.collision.first_closer(qs, self.safe_distance)

    def candidates(self, start: np.ndarray) -> list[tuple[np.ndarray, float]]:
        """Every (q, spin) placing the TCP at pose ``start`` within the margins, any spin."""
        out = []
        for spin in SPINS:
            sols = self.ik.solve(spun_pose(start, spin))
            # _ok(q, False) for every row at once.
            keep = (
                np.all(sols >= self.lo, axis=1)
                & np.all(sols <= self.hi, axis=1)
                & (np.abs(np.sin(sols[:, 4])) >= self.min_sin_q5)
            )
            out += [(q, float(spin)) for q in sols[keep]]
        return out

    def _cost(self, q: np.ndarray, q_prev: np.ndarray) -> float:
        margin_pen = float(np.sum(np.exp(-np.minimum(q - self.lo, self.hi - q) / 0.1)))
        return float(np.linalg.norm(q - q_prev)) + 0.2 * margin_pen + 0.05 / abs(np.sin(q[4]))

    def _scored(
        self, paths: Sequence[Sequence[np.ndarray]], q_prev: np.ndarray, offset: int = 0
    ) -> list[_Candidate]:
        """``(cost, path index + offset, q, spin, key)`` of every start candidate, cheapest
        first; ``key`` (path index + offset, candidate number) names it in a memo."""
        scored = []
        for k, poses in enumerate(paths):
            if self._brush_clear(poses[:1]) == 0:
                continue  # no spin or branch frees a brush too close to the cell
            for j, (q, spin) in enumerate(self.candidates(poses[0])):
                scored.append((self._cost(q, q_prev), k + offset, q, spin, (k + offset, j)))
        scored.sort(key=lambda item: item[:2])
        return scored

    def _first_followed(
        self,
        paths: Sequence[Sequence[np.ndarray]],
        q_prev: np.ndarray,
        checks: int,
        partial: int = 0,
        scored: list[_Candidate] | None = None,
        memo: dict[tuple[int, int], tuple[np.ndarray, int | None]] | None = None,
    ) -> tuple[np.ndarray, float, int] | None:
        """The cheapest candidate over all ``paths`` (pose lists, first pose first) whose
        branch follows its path: ``(q, spin, index of the path)``.

        If none follows a whole path, the candidate following the longest prefix of at
        least ``partial`` sampled poses beyond the first (0: none accepted), cheapest
        first. Cheap rules (continuity, margins, the brush's clearance from the cell, which
        no spin or branch changes) are checked before the full clearance. ``scored``: the
        candidates of :meth:`_scored`, when already computed; ``memo``: what was found for
        candidates already checked, shared between calls on the same paths.
        """
        scored = self._scored(paths, q_prev) if scored is None else scored
        # Per candidate (by its key): its cheap prefix and, once queried, its clearance
        # count; a second pass over the same is cheap.
        memo = {} if memo is None else memo
        samples: dict[int, list[np.ndarray]] = {}
        brush: dict[int, int] = {}
        best: tuple[int, np.ndarray, float, int] | None = None
        for _, k, q, spin, key in scored:
            if k not in samples:
                poses = paths[k]
                idx = np.unique(np.linspace(0, len(poses) - 1, min(checks, len(poses))).astype(int))
                samples[k] = [poses[i] for i in idx[1:]]
                brush[k] = self._brush_clear([poses[0], *samples[k]])
            if brush[k] == 0:
                continue  # the brush itself is too close to the cell at the start
            if key not in memo:
                cheap = self.follow_prefix(q, samples[k][: brush[k] - 1], spin, False)
                memo[key] = (cheap, None)
            prefix, clear = memo[key]
            n = len(prefix) - 1
            whole = n == len(samples[k])
            if not whole and (partial == 0 or n < partial or (best is not None and n <= best[0])):
                continue  # cannot win: spare the clearance queries
            if clear is None:
                clear = self._clear(prefix) - 1  # -1: the start itself is too close
                memo[key] = (prefix, clear)
            n = clear
            if n == len(samples[k]):
                return q, spin, k
            if partial and n >= partial and (best is None or n > best[0]):
                best = (n, q, spin, k)
        return None if best is None else best[1:]

    def choose(
        self, poses: Sequence[np.ndarray], q_prev: np.ndarray, checks: int = 8
    ) -> tuple[np.ndarray, float] | None:
        """The best start configuration for the path ``poses`` (first pose first, tool axes
        as given), and the spin it uses; None if no branch follows the whole path."""
        found = self._first_followed([poses], q_prev, checks)
        return None if found is None else (found[0], found[1])

    def choose_in_cone(
        self,
        positions: Sequence[np.ndarray],
        axis: np.ndarray,
        reference: np.ndarray,
        q_prev: np.ndarray,
        checks: int = 8,
        partial: int = 0,
    ) -> Start | None:
        """The best start for TCP ``positions`` with the tool axis anywhere in the tilt cone
        about ``axis`` (upright first, then each tilt level; see the module docstring),
        spins measured from :func:`radial` (the lean from ``reference``).

        Where no start follows every position at any tilt, the one following the longest
        prefix of at least ``partial`` positions beyond the first (if ``partial`` > 0): near
        the edge of reach, the tracker then paints up to that edge.
        """
        flat: list[list[np.ndarray]] = []
        axes: list[tuple[float, float, np.ndarray]] = []
        scored: list[_Candidate] = []
        memo: dict[tuple[int, int], tuple[np.ndarray, int | None]] = {}
        spin_ref = radial(positions[0], reference)
        for level in iter_cone_levels(axis, reference, self.tilt_tolerance):
            frames = [tool_pose(np.zeros(3), a, spin_ref) for *_, a in level]
            paths = [_poses_along(positions, R) for R in frames]
            level_scored = self._scored(paths, q_prev, len(flat))
            flat += paths
            axes += level
            found = self._first_followed(flat, q_prev, checks, scored=level_scored, memo=memo)
            if found is not None:
                tilt, lean, a = axes[found[2]]
                return Start(found[0], found[1], a, tilt, lean)
            scored += level_scored
        if partial > 0:
            scored.sort(key=lambda item: item[:2])
            found = self._first_followed(flat, q_prev, checks, partial, scored, memo)
            if found is not None:
                tilt, lean, a = axes[found[2]]
                return Start(found[0], found[1], a, tilt, lean)
        return None

    def explain(
        self, position: np.ndarray, axis: np.ndarray, reference: np.ndarray
    ) -> tuple[str, str]:
        """Why no start exists at ``position``: ``(reason, detail)``, reason one of
        "unreachable", "joint limit", "singular", "collision", "tracking".

        Every branch of every spin at every axis of the cone is examined against each rule
        in turn; the detail says what blocks it and what would free it.
        """
        m = self.margins
        lo_raw, hi_raw = self.robot.q_min, self.robot.q_max
        tilt_deg = np.rad2deg(self.tilt_tolerance)
        in_range: list[np.ndarray] = []
        in_margin: list[np.ndarray] = []
        wrist_ok: list[np.ndarray] = []
        groups: list[tuple[float, list[np.ndarray]]] = []  # (brush clearance, its starts)
        for level in cone_levels(axis, reference, self.tilt_tolerance):
            for _, _, a in level:
                T = tool_pose(position, a, reference)
                n_ok = len(wrist_ok)
                for spin in SPINS:
                    base_T_flange = spun_pose(T, spin) @ self.ik.tcp_T_flange
                    for q in (np.array(s) for s in ik_flange_all(base_T_flange)):
                        if np.all(q[:5] >= lo_raw[:5]) and np.all(q[:5] <= hi_raw[:5]):
                            in_range.append(q)
                            if np.all(q[:5] >= self.lo[:5]) and np.all(q[:5] <= self.hi[:5]):
                                in_margin.append(q)
                                if abs(np.sin(q[4])) >= self.min_sin_q5:
                                    wrist_ok.append(q)
                if len(wrist_ok) > n_ok:
                    d_brush = self.collision.brush_clearance(T @ self.ik.tcp_T_flange)
                    groups.append((d_brush, wrist_ok[n_ok:]))
        if not in_range:
            return "unreachable", f"out of reach at any tilt up to {tilt_deg:.1f} deg and any spin"
        if not in_margin:
            return "joint limit", (
                f"inside the joint ranges only within the {np.rad2deg(m.joint):.1f} deg "
                "joint margin"
            )
        if not wrist_ok:
            best = max(abs(float(q[4])) for q in in_margin)
            return "singular", (
                f"wrist singular: |q5| at most {np.rad2deg(best):.2f} deg < "
                f"{np.rad2deg(m.wrist):.1f} deg at any tilt and spin"
            )
        # The best clearance of any start; the brush's own (the same for every spin and
        # branch of an axis) bounds its axis' starts from above, so most are never queried.
        best_d, best_pair = -np.inf, ("", "")
        for d_brush, qs in sorted(groups, key=lambda g: -g[0]):
            if d_brush <= best_d:
                break
            for q in qs:
                res = self.collision.query(q)
                k = int(np.argmin(res.distance))
                if float(res.distance[k]) > best_d:
                    best_d, best_pair = float(res.distance[k]), res.names[k]
        if best_d < self.safe_distance:
            free = (
                f"paintable with {np.floor(best_d * 1e4) / 10:.1f} mm clearance"
                if best_d > 0.0
                else "in contact at every start"
            )
            return "collision", (
                f"collision: {best_pair[0]} / {best_pair[1]} at best {best_d * 1e3:.1f} mm "
                f"< {self.safe_distance * 1e3:.1f} mm ({free})"
            )
        return "tracking", (
            "a start exists here, but no branch stays continuous and within the margins "
            "over the next part of the stroke"
        )

"""The checker's dynamics: joint torques of the thesis' Lagrangian
(:class:`robot.lagrangian.LagrangianDynamics`, casadi), not the planner's pinocchio RNEA,
evaluated in batch: by casadi's virtual machine, or for long trajectories compiled to C once
(cached by source hash; the same values)."""

from __future__ import annotations

import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import asdict
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from robot.lagrangian import LagrangianDynamics
from robot.tool import Brush

__all__ = ["inverse_dynamics_batch"]

log = logging.getLogger(__name__)


def _cache_dir() -> Path:
    root = os.environ.get("PAINTPLAN_CACHE") or os.environ.get("XDG_CACHE_HOME")
    return Path(root) / "paintplan" if root else Path.home() / ".cache" / "paintplan"


def _compile(fn: Any) -> Any | None:
    """Compile a casadi Function to a shared library (cached by source hash), or None."""
    import casadi as ca

    try:
        with tempfile.TemporaryDirectory() as tmp:
            src_name = f"{fn.name()}.c"
            cg = ca.CodeGenerator(src_name, {"with_header": False})
            cg.add(fn)
            cg.generate(tmp + os.sep)
            source = Path(tmp, src_name).read_bytes()
            key = hashlib.sha256(source).hexdigest()[:16]
            lib = _cache_dir() / f"{fn.name()}_{key}.so"
            if not lib.exists():
                compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
                if compiler is None:
                    return None
                log.info("compiling %s with %s (once per installation) ...", fn.name(), compiler)
                lib.parent.mkdir(parents=True, exist_ok=True)
                tmp_lib = Path(tmp, "lib.so")
                started = time.perf_counter()
                subprocess.run(
                    [
                        compiler,
                        "-O1",
                        "-shared",
                        "-fPIC",
                        "-o",
                        str(tmp_lib),
                        str(Path(tmp, src_name)),
                    ],
                    check=True,
                    capture_output=True,
                    timeout=300,
                )
                # Rename into place so concurrent runs never load a half-written library.
                part = lib.with_suffix(f".{os.getpid()}.part")
                shutil.copyfile(tmp_lib, part)
                os.replace(part, lib)
                log.info(
                    "compiled %s in %.1f s -> %s", fn.name(), time.perf_counter() - started, lib
                )
            return ca.external(fn.name(), str(lib))
    except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
        log.warning("cannot compile the Lagrangian (%s); using casadi's virtual machine", exc)
        return None


#: Fewest samples for which :func:`inverse_dynamics_batch` compiles the Lagrangian (once
#: per installation): below, casadi's virtual machine takes less than the compiler would.
COMPILE_MIN_SAMPLES = 20_000
#: Samples per call of the mapped function. A map's set-up grows with its size and a small
#: one is faster per sample (its buffers stay in cache), with the same values.
CHUNK = 2048


@lru_cache(maxsize=8)
def _dynamics_function(brush: Brush, payload_mass: float, compile_c: bool) -> Any:
    """``tau(q, qd, qdd)`` of the thesis' Lagrangian as one casadi Function.

    ``tau = M qdd + C qd + g`` from :class:`LagrangianDynamics`' ``M(q)``, ``K(q, qd)`` and
    ``g(q)``; the Coriolis term ``C qd = (d(M qd)/dq) qd - dK/dq`` takes the directional
    derivative ``(d(M qd)/dq) qd`` by forward-mode AD (``jtimes``), which is the same quantity
    as the class' full Jacobian times ``qd`` at half the operations.
    """
    import casadi as ca

    lag = LagrangianDynamics(brush, payload_mass)
    q, qd, qdd = ca.SX.sym("q", 6), ca.SX.sym("qd", 6), ca.SX.sym("qdd", 6)
    M = lag.mass_matrix_fn(q)
    c = ca.jtimes(M @ qd, q, qd) - ca.gradient(lag.kinetic_energy_fn(q, qd), q)
    tau = ca.cse(M @ qdd + c + lag.gravity_fn(q))
    key = hashlib.sha256(repr((asdict(brush), payload_mass)).encode()).hexdigest()[:8]
    fn = ca.Function(f"paintplan_tau_{key}", [q, qd, qdd], [tau])
    if compile_c:
        compiled = _compile(fn)
        if compiled is not None:
            return compiled
    return fn


@lru_cache(maxsize=8)
def _chunk_map(brush: Brush, payload_mass: float, compile_c: bool) -> Any:
    """:func:`_dynamics_function` mapped over :data:`CHUNK` samples (built once)."""
    return _dynamics_function(brush, payload_mass, compile_c).map(CHUNK)


def inverse_dynamics_batch(
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    brush: Brush | None = None,
    payload_mass: float = 0.0,
    compile_c: bool = True,
) -> np.ndarray:
    """Lagrangian joint torques ``tau = M(q) qdd + C(q, qd) qd + g(q)`` for (N, 6) arrays.

    Evaluated with casadi ``Function.map`` over chunks of :data:`CHUNK` samples; ``compile_c``:
    compiled C (when a compiler works) for :data:`COMPILE_MIN_SAMPLES` samples or more.
    """
    n = len(q)
    key = (brush or Brush(), float(payload_mass), compile_c and n >= COMPILE_MIN_SAMPLES)
    fn = _dynamics_function(*key)
    if n == 0:
        return np.zeros((0, 6))
    args = [np.asarray(a, float).reshape(n, 6).T for a in (q, qd, qdd)]
    out = np.empty((6, n))
    # Each sample is independent: chunk by chunk gives the values of one map over all.
    for a in range(0, n, CHUNK):
        b = min(a + CHUNK, n)
        mapped = _chunk_map(*key) if b - a == CHUNK else fn.map(b - a)
        out[:, a:b] = np.asarray(mapped(*(x[:, a:b] for x in args))).reshape(6, b - a)
    return out.T

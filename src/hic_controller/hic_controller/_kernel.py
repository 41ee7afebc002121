"""The law's algebra as one compiled kernel (numba), for a 1 kHz loop in Python.

One call per control cycle takes Pinocchio's raw outputs (M, h, J₆, J̇θ̇, frame pose) and returns
every torque and diagnostic. Everything inside is written as small loops: at these sizes
(l ≤ 6, m ≤ 7) a BLAS or LAPACK call costs more in its calling overhead and allocation than in
arithmetic, so the kernel has its own Cholesky (M⁻¹), cyclic Jacobi eigen-decomposition (Λ⁻¹ and,
at singular postures, its pseudo-inverse), LU solve (the model-θ̈ loop) and SO(3) log. The maths is
exactly :meth:`hic_controller.law.HicLaw.compute`'s numpy path (``backend="numpy"``), which the
tests compare with this one. Compiled once per machine and cached beside the module (numba
``cache=True``). The compiled functions live in :mod:`hic_controller._kernel_jit` and load on the first use of
one (numba's import and the cache's load are then paid by what runs the law, not by what reads its parameters);
the integer codes both sides share are here.
"""

from __future__ import annotations

import importlib.util

from . import _kernel_codes
from ._kernel_codes import *  # noqa: F403 - the codes, read as _kernel.OK etc.

AVAILABLE = importlib.util.find_spec("numba") is not None  # numba is in requirements.lock

# the compiled functions (hic_controller._kernel_jit), imported on the first use of one of them
COMPILED = ("cycle", "log3", "eigh", "eigh_from", "task_error", "task_inertia", "projector", "subtask_torque",
            "clip_effort", "tank_step", "tank_split", "tank_books", "tank_damper_share")
# and, loaded on their first use (__getattr__), each function of COMPILED
__all__ = ["AVAILABLE", "COMPILED"]
__all__ += _kernel_codes.__all__


def __getattr__(name: str):
    """A compiled function: numba and the kernel's cache load here, once (each is then a plain module attribute);
    None for each when numba is not installed."""
    if name not in COMPILED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    if AVAILABLE:
        from . import _kernel_jit

        globals().update({n: getattr(_kernel_jit, n) for n in COMPILED})
    else:  # pragma: no cover
        globals().update(dict.fromkeys(COMPILED))
    return globals()[name]

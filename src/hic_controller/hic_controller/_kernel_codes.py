"""The integer codes the compiled kernel (:mod:`hic_controller._kernel_jit`) and its caller
(:mod:`hic_controller.law`, :mod:`hic_controller.kernel_path`) share: statuses, task kinds, option slots.
Read through :mod:`hic_controller._kernel`."""

from __future__ import annotations

__all__ = ["OK", "BAD_INPUT", "NOT_FINITE", "TOO_FAST", "TOO_FAR", "TASK_PLANAR", "TASK_POSITION", "TASK_POSE",
           "TASK_DIM", "ACCEL_MODEL", "ACCEL_MEASURED", "ACCEL_NONE", "OPT_HIC", "OPT_TASK_COMP", "OPT_ACCEL",
           "OPT_TASK", "N_IOPT", "FOPT_SINGULAR", "FOPT_MAX_ERR", "N_FOPT"]

# The integer codes shared by the kernel and its caller (hic_controller.law), in one place.
# status of a cycle (the Python side turns them into exceptions or runaway reasons)
OK, BAD_INPUT, NOT_FINITE, TOO_FAST, TOO_FAR = 0, 1, 2, 3, 4
# task kind (hic_common.model.Task) and its dimension l
TASK_PLANAR, TASK_POSITION, TASK_POSE = 0, 1, 2
TASK_DIM = (2, 3, 6)
# θ̈ in the Mj term (hic_controller.law.AccelSource)
ACCEL_MODEL, ACCEL_MEASURED, ACCEL_NONE = 0, 1, 2
# positions in the integer options array iopt
OPT_HIC, OPT_TASK_COMP, OPT_ACCEL, OPT_TASK = 0, 1, 2, 3
N_IOPT = 4
# positions in the float options array fopt
FOPT_SINGULAR, FOPT_MAX_ERR = 0, 1
N_FOPT = 2

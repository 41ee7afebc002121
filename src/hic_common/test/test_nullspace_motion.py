"""RobotModel.nullspace_motion: N dθ with N = I − J̄J, J̄ = M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹ the dynamically consistent inverse."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hic_common.model import load_robot


def test_the_null_space_part_of_a_motion_is_invisible_to_the_task_and_orthogonal_to_its_forces_in_the_inertia():
    """At random postures of the Panda (7 joints, pose task) and the paper's arm (4 joints, planar task): the task
    does not see N dθ (J N dθ = 0), N is a projection (N N dθ = N dθ), the joint motion a task force would cause
    (M⁻¹Jᵀf) has no null-space part, and N dθ is M-orthogonal to it (kinetic energies add)."""
    rng = np.random.default_rng(3)
    for name in ("panda", "planar4"):
        robot = load_robot(name)
        for _ in range(5):
            q = robot.default_q + rng.uniform(-0.5, 0.5, robot.nv)
            dq = rng.normal(size=robot.nv)
            n = robot.nullspace_motion(q, dq)
            data = robot.model.createData()
            M = pin.crba(robot.model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            robot.terms(q, np.zeros(robot.nv))
            J = robot.task_jacobian()
            task_motion = np.linalg.solve(M, J.T @ rng.normal(size=J.shape[0]))
            assert np.linalg.norm(n) > 1e-3, name  # redundant: something is left
            np.testing.assert_allclose(J @ n, 0.0, atol=1e-9)
            np.testing.assert_allclose(robot.nullspace_motion(q, n), n, atol=1e-9)
            np.testing.assert_allclose(robot.nullspace_motion(q, task_motion), 0.0, atol=1e-9)
            assert abs(n @ M @ task_motion) < 1e-9 * (1.0 + np.linalg.norm(n) * np.linalg.norm(task_motion))

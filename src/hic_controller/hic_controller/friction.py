"""Joint friction compensation: the torque the joints' friction takes, given back from the measured velocity.

The model's friction per joint (:mod:`hic_common.joint_dynamics`: Coulomb f_c [N·m], viscous f_v
[N·m·s/rad]) is added to the command::

    τ_f(θ̇) = f_c ⊙ tanh(θ̇ / v_s) + f_v ⊙ θ̇

``v_s`` [rad/s] smooths the sign of θ̇: at |θ̇| = v_s the Coulomb part is 76 % of f_c, at 3 v_s 99.5 %.
What it can do: while a joint slides, the law's impedance acts on an arm without friction (as far as f_c,
f_v are the joint's). What it cannot do: at rest (θ̇ = 0) it gives nothing, and no velocity-based term can
know which way a stuck joint would move; dry friction then holds the arm anywhere in a band around the
target where the law's torque is below f_c (for the hand: |K_e δx| ≲ |J̄ᵀ f_c|). A larger ``v_s`` is gentler
on a noisy velocity and compensates less of a slow creep; the slope f_c / v_s near θ̇ = 0 is a negative
damping that the law's joint damping and the plant's own friction must exceed.

The term is passive only while f_c, f_v are not above the joint's real friction (it then returns at most
what friction takes): an overestimate drives the arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FrictionCompensation"]


@dataclass(frozen=True)
class FrictionCompensation:
    """τ_f(θ̇) of the module docstring: ``coulomb`` f_c [N·m], ``viscous`` f_v [N·m·s/rad] per joint, ``velocity``
    v_s [rad/s] > 0."""

    coulomb: np.ndarray
    viscous: np.ndarray
    velocity: float

    def __post_init__(self) -> None:
        if not self.velocity > 0.0:
            raise ValueError(f"friction velocity v_s must be > 0 rad/s, got {self.velocity}")

    def torque(self, v: np.ndarray) -> np.ndarray:
        """τ_f [N·m] at joint velocity θ̇ [rad/s]."""
        return self.coulomb * np.tanh(v / self.velocity) + self.viscous * v

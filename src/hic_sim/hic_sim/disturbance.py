"""Disturbance profiles: the world-frame wrench F(t) = [f; n] applied at the end-effector."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hic_common.errors import ConfigError

__all__ = ["PROFILES", "Disturbance"]

PROFILES = ("none", "step", "pulse", "ramp", "sine", "impulse")


@dataclass(frozen=True)
class Disturbance:
    """F(t) for a profile; ``force`` [N] and ``torque`` [N·m] are the amplitude (world frame).

    - ``step``: amplitude from ``start_time`` on.
    - ``pulse``: amplitude during [start_time, start_time + duration).
    - ``ramp``: 0 → amplitude linearly over ``duration``, then held.
    - ``sine``: amplitude · sin(2π ``frequency`` (t − start_time)) from start_time, for
      ``duration`` if positive, else for ever.
    - ``impulse``: one sample wide (``dt``): amplitude during [start_time, start_time + dt).
    """

    profile: str = "step"
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_time: float = 0.0  # [s]
    duration: float = 0.0  # [s]
    frequency: float = 1.0  # [Hz]
    dt: float = 0.001  # [s], width of an impulse

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ConfigError("profile", f"'{self.profile}' is not one of {PROFILES}")
        for name in ("force", "torque"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.isfinite(value).all():
                raise ConfigError(name, "must be 3 finite values (world frame)")
        if self.duration < 0 or self.frequency < 0 or self.dt <= 0:
            raise ConfigError("duration", "duration and frequency must be >= 0 and dt > 0")
        if self.profile in ("pulse", "ramp") and self.duration <= 0:
            raise ConfigError("duration", f"profile '{self.profile}' needs duration > 0")
        amplitude = np.concatenate([np.asarray(self.force, float), np.asarray(self.torque, float)])
        object.__setattr__(self, "_amplitude", amplitude)  # (frozen: set once, read every cycle)

    @property
    def amplitude(self) -> np.ndarray:
        return self._amplitude.copy()

    def scale(self, t: float) -> float:
        """The profile's factor at time t [s] (0 before start_time)."""
        s = t - self.start_time
        eps = 1e-9
        if self.profile == "none" or s < -eps:
            return 0.0
        if self.profile == "step":
            return 1.0
        if self.profile == "pulse":
            return 1.0 if s < self.duration - eps else 0.0
        if self.profile == "ramp":
            return min(max(s, 0.0) / self.duration, 1.0)
        if self.profile == "sine":
            if self.duration > 0 and s >= self.duration - eps:
                return 0.0
            return float(np.sin(2.0 * np.pi * self.frequency * max(s, 0.0)))
        return 1.0 if s < self.dt - eps else 0.0  # impulse

    def __call__(self, t: float) -> np.ndarray:
        """F(t) = [fx, fy, fz, nx, ny, nz] [N, N·m]."""
        return self.scale(t) * self._amplitude

"""A fault's start and end, logged once each: what every loop that runs the controller reports with (rclpy-free:
it takes any logger with ``warning`` and ``info``)."""

from __future__ import annotations

import time

from .cycle import CycleOutcome
from .stability import StabilityGuard
from .tank import EnergyTank

__all__ = ["FaultLog", "report_cycle", "tank_reason", "TANK_FAULT"]

TANK_FAULT = "passivity tank"


class FaultLog:
    """Logs a fault once when it starts (with its reason) and once when it clears.

    A fault that comes and goes (a stray publisher's bad message between good ones, 100 times a
    second) is not logged each time: the same fault and reason again within ``quiet`` seconds of
    its last report is only counted, and the next report says how often it recurred meanwhile."""

    def __init__(self, logger, quiet: float = 5.0) -> None:
        self._logger = logger
        self._quiet = quiet
        self._active: dict[str, str] = {}
        self._reported: dict[tuple[str, str], float] = {}  # (name, reason) -> when last logged [s, monotonic]
        self._repeats: dict[tuple[str, str], int] = {}
        self._loud: set[str] = set()  # active faults whose start was logged (their clearing is logged too)
        self.seen: list[str] = []  # every fault raised so far, in order
        self.changes = 0  # faults started or cleared so far (a decimated status goes out at each change)

    def set(self, name: str, active: bool, reason: str = "") -> None:
        if active and self._active.get(name) != reason:  # new, or a different reason
            self.changes += 1
            self._active.pop(name, None)
            self._active[name] = reason
            if name not in self.seen:
                self.seen.append(name)
            key, now = (name, reason), time.monotonic()
            last = self._reported.get(key)
            if last is not None and now - last < self._quiet:
                self._repeats[key] = self._repeats.get(key, 0) + 1
                return
            again = self._repeats.pop(key, 0)
            self._reported[key] = now
            self._loud.add(name)
            self._logger.warning(f"{name}: {reason}" + (f" (and {again} more times since its last report)"
                                                        if again else ""))
        elif not active and name in self._active:
            self.changes += 1
            del self._active[name]
            if name in self._loud:
                self._loud.discard(name)
                self._logger.info(f"{name}: cleared")

    def error(self, text: str) -> None:
        """An error the loop stopped on (a law failure, a runaway): said at once, every time."""
        self._logger.error(text)

    def is_active(self, name: str) -> bool:
        return name in self._active

    @property
    def active(self) -> tuple[str, ...]:
        """The faults active now, oldest first."""
        return tuple(self._active)

    def reason(self) -> str:
        """The reason of the most recent active fault ('' when none)."""
        return next(reversed(self._active.values()), "")


def report_cycle(faults: FaultLog, out: CycleOutcome, guard: StabilityGuard | None, guard_was_acting: bool,
                 tank: EnergyTank | None = None) -> bool:
    """The faults a cycle's outcome starts or clears: an input the law refused, a law failure or a runaway (the
    safe stop said as an error), the stability guard's fade, the passivity tank's scaling, a singular posture,
    saturation. Returns whether the guard is acting now (the next call's ``guard_was_acting``)."""
    if out.tau is None:  # the law refused this cycle's input: nothing was sent
        faults.set("input rejected", True, out.rejected)
        return guard_was_acting
    if out.failure:
        faults.error(f"{out.failure}; safe stop (zero efforts)")
        return guard_was_acting
    acting = guard is not None and guard.acting
    if acting != guard_was_acting:  # said when it starts (with its cause) and when it ends
        faults.set("stability guard", acting,
                   f"the law's frozen closed loop grows at {guard.rate:.3g} 1/s (> stability_guard_rate "
                   f"{guard.rate_limit:g}): fading the sub-task (W to I, then Mj, then Kj), the end-effector "
                   "impedance kept; scripts/hic stability CONFIG tells why and which W is stable here")
    if tank is not None and tank.acting != faults.is_active(TANK_FAULT):  # said when it starts and when it ends
        faults.set(TANK_FAULT, tank.acting, tank_reason(tank))
    r = out.result
    if r is not None:
        if out.runaway:
            faults.set("runaway stopped", True, out.runaway)
            faults.error(f"runaway: {out.runaway}; safe stop (zero efforts) until restart")
        faults.set("singular posture", r.singular, "J near singular: damped inverse in use")
        faults.set("torque saturated", r.saturated, "efforts clipped to effort_limits")
    return acting


def tank_reason(tank: EnergyTank) -> str:
    """Why the tank scales the command (one text while it acts: the scales and energies, which change every
    cycle, are in the status)."""
    return ("passivity tank empty: the sub-task scaled down, then if need be the end-effector law's inertia shaping "
            "(tank_subtask_scale, tank_scale, tank_energy in ~/status), so that the controller never gives the arm "
            f"more energy than it took (tank_min_energy {tank.options.floor:g} J); the law here puts energy in "
            "(an unstable W, a pumping gain, a far target): scripts/hic stability CONFIG tells where, "
            "tank_initial_energy / tank_subtask_energy give it more")

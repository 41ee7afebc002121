"""hic's exceptions: each names what was wrong, why, and (where there is one) the fix.

``HicError`` is the base of every error hic raises on purpose; a node's ``main()`` turns one
raised at start-up into ``prog: message`` and exit code 2, never a traceback.

- :class:`ConfigError`: a parameter, option or profile that cannot be used (unknown name, wrong
  type, out of range, a choice not offered). :class:`GainError` is its kind for gain and
  weighting matrices (not SPD, wrong size).
- :class:`ModelError`: a robot model, frame, joint or task that cannot be used.
- :class:`InputError`: a state or measurement handed to a computation is malformed (NaN, size).
"""

from __future__ import annotations

__all__ = ["HicError", "ConfigError", "GainError", "ModelError", "InputError"]


class HicError(Exception):
    """Base class of every error hic raises on purpose."""


class ConfigError(HicError, ValueError):
    """A configuration value (parameter, option, profile) is refused; ``name`` says which."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(f"{name}: {reason}" if name else reason)
        self.name = name
        self.reason = reason


class GainError(ConfigError):
    """A gain (or weighting) matrix is malformed: wrong size, not finite, not SPD, out of range."""

    def __init__(self, name: str, reason: str) -> None:
        HicError.__init__(self, f"gain '{name}': {reason}")
        self.name = name
        self.reason = reason


class ModelError(HicError, ValueError):
    """A robot model, frame, task or configuration that cannot be used."""


class InputError(HicError, ValueError):
    """A state or measurement handed to the law is malformed (wrong length, NaN)."""

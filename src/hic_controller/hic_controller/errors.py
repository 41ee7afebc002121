"""Project exceptions: each says what was wrong and why."""

from __future__ import annotations


class HicError(Exception):
    """Base class of every error hic raises on purpose."""


class GainError(HicError, ValueError):
    """A gain (or weighting) matrix is malformed: wrong size, not finite, not SPD, out of range."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(f"gain '{name}': {reason}")
        self.name = name
        self.reason = reason


class ModelError(HicError, ValueError):
    """A robot model, frame, task or configuration that cannot be used."""


class InputError(HicError, ValueError):
    """A state or measurement handed to the law is malformed (wrong length, NaN)."""

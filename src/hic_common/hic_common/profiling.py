"""Where a node's time goes, per step: opt-in section timers (``HIC_PROFILE=DIR``), no cost when off.

With ``HIC_PROFILE`` set to a folder, every node process accumulates the wall time [ns] of named
sections — the executor's wait, its wait-set rebuild, each topic's take and callback, and the
sections a node marks itself (``integrate``, ``law``, ``publish status`` ...) — and writes
``DIR/<node>.json`` when it ends: ``{section: [calls, total_ns]}``. ``scripts/bench dds`` runs the
lockstep loop so and prints the breakdown per step. Off (the default), :data:`PROFILE` is None and
a marked section costs one global lookup and a comparison.

Sections nest (a callback includes the sections it marks); the executor's own sections
(``wait``, ``executor``, ``take <topic>``, ``callback <topic>``, ``timer <name>``) do not overlap
and add up to the process's wall time.
"""

from __future__ import annotations

import atexit
import json
import os
import pathlib
import time

__all__ = ["Profile", "PROFILE", "name_process", "now"]

now = time.perf_counter_ns


class Profile:
    """Calls and total time [ns] per named section, written to ``<folder>/<name>.json`` at exit."""

    def __init__(self, folder: pathlib.Path) -> None:
        self.folder = folder
        self.name = f"pid{os.getpid()}"
        self.sections: dict[str, list[int]] = {}
        self.started = now()
        atexit.register(self.write)

    def add(self, section: str, ns: int) -> None:
        entry = self.sections.get(section)
        if entry is None:
            self.sections[section] = [1, ns]
        else:
            entry[0] += 1
            entry[1] += ns

    def write(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        data = {"wall_ns": now() - self.started, "sections": self.sections}
        (self.folder / f"{self.name}.json").write_text(json.dumps(data, indent=1))


def name_process(name: str) -> None:
    """Name this process's profile file after its node (``<name>.json``)."""
    if PROFILE is not None:
        PROFILE.name = name.strip("/").replace("/", ".") or PROFILE.name


PROFILE: Profile | None = Profile(pathlib.Path(os.environ["HIC_PROFILE"])) if os.environ.get("HIC_PROFILE") else None
"""This process's profile, or None (profiling off). Set at import from the environment, so that
``from hic_common.profiling import PROFILE`` sees it."""

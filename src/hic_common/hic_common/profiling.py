"""Where a node's time goes, per step: opt-in section timers (``HIC_PROFILE=DIR``), no cost when off.

With ``HIC_PROFILE`` set to a folder, every node process accumulates the wall time [ns] of named
sections — the executor's wait, its wait-set rebuild, each topic's take and callback, and the
sections a node marks itself (``integrate``, ``law``, ``publish status`` ...) — and writes
``DIR/<node>.json`` when it ends: ``{section: [calls, wall_ns, cpu_ns]}`` (wall: perf_counter,
includes being preempted; cpu: this thread's CPU time), with the process's wall and CPU time (all
threads: DDS's own receive threads too). ``scripts/bench dds`` runs the
lockstep loop so and prints the breakdown per step. Off (the default), :data:`PROFILE` is None and
a marked section costs one global lookup and a comparison.

Sections nest (a callback includes the sections it marks); the executor's own sections
(``wait``, ``executor``, ``take <topic>``, ``callback <topic>``, ``timer <name>``) do not overlap
and add up to the process's wall time.
"""

from __future__ import annotations

import atexit
import functools
import json
import os
import pathlib
import time

__all__ = ["Profile", "PROFILE", "name_process", "now", "cpu", "timed", "loop_starts"]

now = time.perf_counter_ns
cpu = time.thread_time_ns


class Profile:
    """Calls and total time [ns] per named section, written to ``<folder>/<name>.json`` at exit."""

    def __init__(self, folder: pathlib.Path) -> None:
        self.folder = folder
        self.name = f"pid{os.getpid()}"
        self.sections: dict[str, list[int]] = {}
        self.reset()
        self.loop_started = False
        atexit.register(self.write)

    def add(self, section: str, ns: int, cpu_ns: int = 0) -> None:
        entry = self.sections.get(section)
        if entry is None:
            self.sections[section] = [1, ns, cpu_ns]
        else:
            entry[0] += 1
            entry[1] += ns
            entry[2] += cpu_ns

    def reset(self) -> None:
        """Forget what was measured so far (e.g. the law's first call, which compiles it)."""
        self.sections.clear()
        self.started = now()
        self.cpu_started = time.process_time_ns()

    def write(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        data = {"wall_ns": now() - self.started, "cpu_ns": time.process_time_ns() - self.cpu_started,
                "sections": self.sections}
        (self.folder / f"{self.name}.json").write_text(json.dumps(data, indent=1))


def name_process(name: str) -> None:
    """Name this process's profile file after its node (``<name>.json``)."""
    if PROFILE is not None:
        PROFILE.name = name.strip("/").replace("/", ".") or PROFILE.name


PROFILE: Profile | None = Profile(pathlib.Path(os.environ["HIC_PROFILE"])) if os.environ.get("HIC_PROFILE") else None
"""This process's profile, or None (profiling off). Set at import from the environment, so that
``from hic_common.profiling import PROFILE`` sees it."""


def timed(section: str):
    """Decorator: the function's wall time added to ``section`` of the profile; the function itself,
    unchanged, when profiling is off (decided at import: no cost at all then)."""
    def wrap(fn):
        if PROFILE is None:
            return fn

        @functools.wraps(fn)
        def inner(*args, **kwargs):
            t, c = now(), cpu()
            try:
                return fn(*args, **kwargs)
            finally:
                PROFILE.add(section, now() - t, cpu() - c)
        return inner
    return wrap


def loop_starts() -> None:
    """The loop's first event in this process (step 0, the first state, the first tick): what was
    measured before (imports, the law's compilation, discovery) is forgotten, once."""
    if PROFILE is not None and not PROFILE.loop_started:
        PROFILE.reset()
        PROFILE.loop_started = True

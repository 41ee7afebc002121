"""Rewrite the wheel builder's Python paths in the ROS wheels' exported CMake files.

The ROS 2 Jazzy wheels' exported targets name ``/opt/python/cp311-cp311/include/python3.11``
and that interpreter's numpy include directory; CMake then refuses to configure any
interface package (see shared/ROS_FROM_PIP.md, trap 3). This replaces them with this
interpreter's include directory and ``numpy.get_include()``. Idempotent.
"""

from __future__ import annotations

import pathlib
import sys
import sysconfig

import numpy

BUILDER = "/opt/python/cp311-cp311"


def main() -> int:
    prefix = pathlib.Path(sys.prefix)
    replacements = {
        f"{BUILDER}/lib/python3.11/site-packages/numpy/_core/include": numpy.get_include(),
        f"{BUILDER}/include/python3.11": sysconfig.get_paths()["include"],
    }
    count = 0
    for path in (prefix / "share").glob("*/cmake/**/*.cmake"):
        text = path.read_text(errors="surrogateescape")
        if BUILDER not in text:
            continue
        for old, new in replacements.items():
            text = text.replace(old, new)
        path.write_text(text, errors="surrogateescape")
        count += 1
    print(f"CMake path fix: rewrote {count} files under {prefix / 'share'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The world the arm can touch (the MuJoCo engine): objects from the simulator's ``scene_objects`` parameter.

Each entry is one YAML flow mapping (a ROS parameter cannot hold a list of mappings)::

    scene_objects: ["{name: table, shape: box, position: [0.5, 0.0, 0.2], size: [0.3, 0.3, 0.02], friction: 0.8}"]

=====================  ===========================================================================================
``name``               unique, required
``shape``              ``plane`` | ``box`` | ``sphere`` | ``cylinder``
``position``           [m] the object's centre in the world (3 values; default the origin)
``rpy``                [rad] its orientation, URDF's roll-pitch-yaw (default none)
``size``               [m] box: 3 half-extents; sphere: [radius]; cylinder: [radius, half-length] (along its z);
                       plane: [] infinite, or [half-x, half-y] (its normal is its z)
``friction``           Coulomb coefficient μ of sliding (default 1.0)
``contact_time``       [s] the contact's time constant: a penetration decays like a mass-spring-damper with this
                       time constant (MuJoCo's solref[0]; default 0.02; at least 2 steps of the simulator's dt)
``contact_damping``    the damping ratio of that mass-spring-damper (solref[1]; default 1.0 = critical)
``contact_impedance``  [d0, d1, width]: MuJoCo's solimp, the share 0 < d < 1 of that spring-damper the contact
                       acts with, from d0 at first touch to d1 at ``width`` [m] of penetration (default
                       [0.9, 0.95, 0.001], MuJoCo's); a low d0 over millimetres is a soft pad (a rubber fingertip)
=====================  ===========================================================================================

Pure: no MuJoCo here; :mod:`hic_sim.mujoco_engine` builds the geoms, reads a ``scene_file`` and says what scene a
simulator's parameters describe (``scene_of``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from hic_common.errors import ConfigError

__all__ = ["SHAPES", "SCENE_PARAMS", "SceneObject", "parse_scene", "rpy_matrix"]

SHAPES = {"plane": (0, 2), "box": (3,), "sphere": (1,), "cylinder": (2,)}  # shape -> accepted len(size)
SCENE_PARAMS = ("scene_objects", "scene_file")  # the simulator's parameters that give the arm a scene (MuJoCo only)
_KEYS = ("name", "shape", "position", "rpy", "size", "friction", "contact_time", "contact_damping",
         "contact_impedance")
DEFAULT_IMPEDANCE = (0.9, 0.95, 0.001)  # MuJoCo's own solimp [d0, d1, width [m]]


@dataclass(frozen=True)
class SceneObject:
    """One object of the scene (see the module for the fields and units)."""

    name: str
    shape: str
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    size: tuple[float, ...] = ()
    friction: float = 1.0
    contact_time: float = 0.02
    contact_damping: float = 1.0
    contact_impedance: tuple[float, float, float] = DEFAULT_IMPEDANCE


def _vector(entry: str, key: str, value, n: int | tuple[int, ...]) -> tuple[float, ...]:
    sizes = (n,) if isinstance(n, int) else n
    try:
        out = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise ConfigError("scene_objects", f"{entry}: {key} must be a list of numbers, got {value!r}") from None
    if len(out) not in sizes or not all(math.isfinite(x) for x in out):
        want = " or ".join(str(s) for s in sizes)
        raise ConfigError("scene_objects", f"{entry}: {key} needs {want} finite values, got {list(out)}")
    return out


def _number(entry: str, key: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ConfigError("scene_objects", f"{entry}: {key} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ConfigError("scene_objects", f"{entry}: {key} must be finite, got {value!r}")
    return x


def parse_scene(entries: Iterable[str], dt: float) -> list[SceneObject]:
    """The objects of ``scene_objects`` (see the module); ConfigError naming the entry and the fix. ``dt`` [s]: the
    simulator's step (a contact faster than two steps cannot be integrated)."""
    import yaml

    objects: list[SceneObject] = []
    for i, text in enumerate(entries):
        where = f"entry {i}"
        try:
            raw = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ConfigError("scene_objects", f"{where} is not a YAML mapping ({str(exc).splitlines()[0]}): "
                                               f"{text!r}") from None
        if not isinstance(raw, dict):
            raise ConfigError("scene_objects", f"{where} must be a mapping like \"{{name: table, shape: box, "
                                               f"size: [0.3, 0.3, 0.02]}}\", got {text!r}")
        unknown = sorted(set(raw) - set(_KEYS))
        if unknown:
            raise ConfigError("scene_objects", f"{where}: unknown key(s) {unknown} (keys: {list(_KEYS)})")
        name = str(raw.get("name", "")).strip()
        if not name:
            raise ConfigError("scene_objects", f"{where} needs a name")
        where = f"'{name}'"
        if any(o.name == name for o in objects):
            raise ConfigError("scene_objects", f"{where} is named twice")
        shape = str(raw.get("shape", ""))
        if shape not in SHAPES:
            raise ConfigError("scene_objects", f"{where}: unknown shape '{shape}' (shapes: {list(SHAPES)})")
        size = _vector(where, "size", raw.get("size", []), SHAPES[shape])
        if any(s <= 0.0 for s in size):
            raise ConfigError("scene_objects", f"{where}: size must be > 0 [m], got {list(size)}")
        friction = _number(where, "friction", raw.get("friction", 1.0))
        if friction < 0.0:
            raise ConfigError("scene_objects", f"{where}: friction must be >= 0, got {friction}")
        tc = _number(where, "contact_time", raw.get("contact_time", 0.02))
        if tc < 2.0 * dt:
            raise ConfigError("scene_objects", f"{where}: contact_time {tc} s is shorter than two simulator steps "
                                               f"(2 dt = {2.0 * dt} s): MuJoCo cannot integrate it; use >= {2.0 * dt}")
        damping = _number(where, "contact_damping", raw.get("contact_damping", 1.0))
        if damping <= 0.0:
            raise ConfigError("scene_objects", f"{where}: contact_damping must be > 0, got {damping}")
        d0, d1, width = _vector(where, "contact_impedance", raw.get("contact_impedance", DEFAULT_IMPEDANCE), 3)
        if not (0.0 < d0 < 1.0 and 0.0 < d1 < 1.0) or width <= 0.0:
            raise ConfigError("scene_objects", f"{where}: contact_impedance [d0, d1, width] needs 0 < d0, d1 < 1 and "
                                               f"width > 0 [m], got {[d0, d1, width]}")
        objects.append(SceneObject(name, shape, _vector(where, "position", raw.get("position", (0, 0, 0)), 3),
                                   _vector(where, "rpy", raw.get("rpy", (0, 0, 0)), 3), size, friction, tc,
                                   damping, (d0, d1, width)))
    return objects


def rpy_matrix(rpy) -> np.ndarray:
    """The rotation matrix of URDF's roll-pitch-yaw [rad]: R = Rz(yaw) Ry(pitch) Rx(roll) (Pinocchio's)."""
    import pinocchio as pin

    return pin.rpy.rpyToMatrix(np.asarray(rpy, dtype=float))

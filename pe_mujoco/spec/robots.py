"""The robots: every folder ``models/NAME/`` holding ``robot.xml`` and ``robot.toml`` is one.

A robot is its MJCF (``robot.xml``, Menagerie style, the element names of
:mod:`pe_mujoco.spec.constants`; mass from explicit inertials) and a small calibration file
(``robot.toml``: the numbers MuJoCo gives only on the scene's floor). :func:`robot` reads both
once per process into a :class:`RobotSpec`: wheel radius, track, chassis size, mass and motor
limits are read from the MJCF itself (its defaults resolved as MuJoCo's compiler does, without
importing MuJoCo), so the file is the one definition; every consumer (the wheel layer, the
scene, the contact monitor, the theory's envelope, recordings and videos, the batch's model
key) takes them from here. A scenario picks one with ``mujoco.robot`` (both robots of a scene
are that robot). Adding a robot is adding its folder: ``tests/test_models.py`` discovers every
folder and checks it.
"""

from __future__ import annotations

import functools
import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from pe_mujoco.spec import constants as C

#: The robot a scenario gets when ``mujoco.robot`` is not given.
DEFAULT_ROBOT = "jackal_class"


def robot_folders() -> dict[str, Path]:
    """{name: folder} of every robot under ``models/`` (a folder with robot.xml and robot.toml)."""
    return {
        p.parent.name: p.parent
        for p in sorted(C.MODELS_DIR.glob("*/robot.toml"))
        if (p.parent / "robot.xml").is_file()
    }


ROBOTS: tuple[str, ...] = tuple(robot_folders())


@dataclass(frozen=True)
class RobotSpec:
    """One robot's numbers (SI): read from its MJCF and its calibration file.

    Attributes:
        name: the folder name (``mujoco.robot``); title, description: for people.
        folder: ``models/NAME``; ``mjcf`` is ``folder / "robot.xml"``.
        wheel_radius_m: the wheel collision sphere's radius (m).
        track_m: distance between the wheel centres (m).
        mass_kg: total mass (kg).
        wheel_speed_limit_rad_s: the motors' ctrlrange (rad/s): the default wheel-speed limit.
        torque_limit_nm: the motors' forcerange (N m): the default torque limit.
        motor_kv: the velocity servos' gain (N m s/rad).
        chassis_half_extents_m: the chassis collision box's half sizes (m).
        rolling_radius_m: effective rolling radius under load (m), calibrated on the floor.
        settled_axle_height_m: axle height at rest on the floor (m), calibrated.
    """

    name: str
    title: str
    description: str
    folder: Path
    wheel_radius_m: float
    track_m: float
    mass_kg: float
    wheel_speed_limit_rad_s: float
    torque_limit_nm: float
    motor_kv: float
    chassis_half_extents_m: tuple[float, float, float]
    rolling_radius_m: float
    settled_axle_height_m: float

    @property
    def mjcf(self) -> Path:
        return self.folder / "robot.xml"

    @property
    def top_speed_m_s(self) -> float:
        """Forward speed at the wheel-speed limit (m/s)."""
        return self.wheel_speed_limit_rad_s * self.wheel_radius_m

    @property
    def contact_distance_m(self) -> float:
        """Centre distance (m) below which two chassis of this robot may touch: twice the
        half-diagonal of the chassis footprint."""
        hx, hy, _ = self.chassis_half_extents_m
        return 2.0 * math.hypot(hx, hy)


class _Mjcf:
    """Attribute lookup in an MJCF file as MuJoCo's compiler resolves defaults: an element's
    own attribute, else its class's (its ``class``, or the nearest enclosing ``childclass``),
    else that class's parents' up to the top default. Reads the file without MuJoCo, so a
    kinematic run can know its robot without importing it (tests/test_models.py holds every
    number read here against the compiled model)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.root = ET.parse(path).getroot()
        self.parent = {c: p for p in self.root.iter() for c in p}
        self.classes: dict[str, ET.Element] = {
            d.get("class", "main"): d for d in self.root.iter("default")
        }

    def find(self, tag: str, name: str) -> ET.Element:
        for e in self.root.iter(tag):
            if e.get("name") == name:
                return e
        raise ValueError(f"{self.path}: no <{tag} name={name!r}> (pe_mujoco.spec.constants)")

    def _class_of(self, e: ET.Element) -> str | None:
        if e.get("class"):
            return e.get("class")
        p = self.parent.get(e)
        while p is not None:
            if p.get("childclass"):
                return p.get("childclass")
            p = self.parent.get(p)
        return None

    def attr(self, e: ET.Element, key: str, tag: str | None = None) -> list[float]:
        """``key`` of element ``e`` as numbers; ``tag``: the default element's tag when it
        differs from ``e``'s (an actuator's class holds e.g. ``<velocity>``)."""
        tag = tag or e.tag
        if e.get(key) is not None:
            return [float(v) for v in e.get(key).split()]
        cls = self._class_of(e)
        d = self.classes.get(cls) if cls else None
        while d is not None:
            for child in d:
                if child.tag == tag and child.get(key) is not None:
                    return [float(v) for v in child.get(key).split()]
            d = self.parent.get(d)
            d = d if d is not None and d.tag == "default" else None
        raise ValueError(f"{self.path}: <{e.tag} name={e.get('name')!r}> has no {key!r}")


@functools.cache
def robot(name: str = DEFAULT_ROBOT) -> RobotSpec:
    """The robot ``name`` (a folder of ``models/``), read and compiled once per process."""
    folders = robot_folders()
    if name not in folders:
        raise ValueError(f"mujoco.robot={name!r}: allowed {', '.join(folders)} (models/*/)")
    folder = folders[name]
    cal = tomllib.loads((folder / "robot.toml").read_text())
    x = _Mjcf(folder / "robot.xml")
    wheel = x.find("geom", C.WHEEL_GEOMS[0])
    left, right = (x.find("body", b) for b in (C.LEFT_WHEEL_BODY, C.RIGHT_WHEEL_BODY))
    motor = x.find("velocity", C.MOTORS[0])
    chassis = x.find("geom", C.CHASSIS_GEOM)
    masses = [x.attr(e, "mass")[0] for e in x.root.iter("inertial")]
    return RobotSpec(
        name=name,
        title=str(cal.get("name", name)),
        description=str(cal.get("description", "")),
        folder=folder,
        wheel_radius_m=x.attr(wheel, "size")[0],
        track_m=x.attr(left, "pos")[1] - x.attr(right, "pos")[1],
        mass_kg=math.fsum(masses),
        wheel_speed_limit_rad_s=x.attr(motor, "ctrlrange")[1],
        torque_limit_nm=x.attr(motor, "forcerange")[1],
        motor_kv=x.attr(motor, "kv")[0],
        chassis_half_extents_m=tuple(x.attr(chassis, "size")),
        rolling_radius_m=float(cal["rolling_radius_m"]),
        settled_axle_height_m=float(cal["settled_axle_height_m"]),
    )

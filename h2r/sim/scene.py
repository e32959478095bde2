"""Randomised table-top scenes: layout sampling and the MuJoCo world around the robot.

World frame: the robot base at the origin, z up, the table top at z = 0 in front of the robot (+x).
Every geom this module adds is named ``scene/...``; all other geoms of a built world are the robot's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from h2r.sim.camera import CameraPath

SCENE_PREFIX = "scene/"
ROBOT_PREFIX = "robot/"
SHAPES = ("box", "cylinder", "sphere")
COLOURS = {
    "red": (0.8, 0.1, 0.1), "green": (0.1, 0.65, 0.2), "blue": (0.1, 0.25, 0.85), "yellow": (0.9, 0.8, 0.1),
    "orange": (0.95, 0.5, 0.1), "purple": (0.5, 0.2, 0.7), "white": (0.92, 0.92, 0.9), "black": (0.08, 0.08, 0.08),
}
TABLES = {"wooden": (0.55, 0.4, 0.25), "grey": (0.5, 0.5, 0.52), "white": (0.85, 0.85, 0.82),
          "dark": (0.2, 0.18, 0.16)}


@dataclass(frozen=True)
class SceneConfig:
    """Ranges the scene randomisation draws from (metres, radians, kilograms)."""

    n_objects: tuple[int, int] = (3, 5)
    half_size_m: tuple[float, float] = (0.018, 0.032)
    mass_kg: tuple[float, float] = (0.05, 0.4)
    workspace_x_m: tuple[float, float] = (0.38, 0.62)
    workspace_y_m: tuple[float, float] = (-0.22, 0.22)
    min_gap_m: float = 0.05
    camera_distance_m: tuple[float, float] = (0.95, 1.25)
    camera_azimuth: tuple[float, float] = (-1.0, 1.0)
    camera_elevation: tuple[float, float] = (0.45, 0.85)
    camera_fovy: tuple[float, float] = (0.65, 0.8)
    moving_sweep: tuple[float, float] = (0.25, 0.45)
    light_intensity: tuple[float, float] = (0.5, 0.9)


@dataclass(frozen=True)
class SceneObject:
    """One free object on the table; ``half_size_m`` is (x, y, z) half-extents, ``yaw`` about world z."""

    name: str
    shape: str
    colour: str
    half_size_m: tuple[float, float, float]
    mass_kg: float
    pos_m: tuple[float, float, float]
    yaw: float


@dataclass(frozen=True)
class Light:
    pos_m: tuple[float, float, float]
    diffuse: float


@dataclass(frozen=True)
class SceneLayout:
    """A sampled scene: table, objects, lights, ambient level and the cameras."""

    table: str
    objects: tuple[SceneObject, ...]
    lights: tuple[Light, ...]
    ambient: float
    cameras: tuple[CameraPath, ...]

    def description(self) -> str:
        """A short scene description (appearance only)."""
        names = [f"{'an' if o.colour[0] in 'aeiou' else 'a'} {o.colour} {o.shape}" for o in self.objects]
        listing = ", ".join(names[:-1]) + f" and {names[-1]}" if len(names) > 1 else names[0]
        return f"A robot arm at a {self.table} table with {listing} on it."


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(*bounds))


def _sample_object(rng: np.random.Generator, cfg: SceneConfig, index: int, xy: np.ndarray) -> SceneObject:
    shape = SHAPES[int(rng.integers(len(SHAPES)))]
    a, b = _uniform(rng, cfg.half_size_m), _uniform(rng, cfg.half_size_m)
    if shape == "box":
        half = (a, b, _uniform(rng, (cfg.half_size_m[0], 1.3 * cfg.half_size_m[1])))
    elif shape == "cylinder":
        half = (a, a, _uniform(rng, (cfg.half_size_m[0], 1.3 * cfg.half_size_m[1])))
    else:
        half = (a, a, a)
    colour = list(COLOURS)[int(rng.integers(len(COLOURS)))]
    return SceneObject(name=f"object{index}", shape=shape, colour=colour, half_size_m=half,
                       mass_kg=_uniform(rng, cfg.mass_kg), pos_m=(float(xy[0]), float(xy[1]), half[2]),
                       yaw=_uniform(rng, (-math.pi, math.pi)))


def _sample_positions(rng: np.random.Generator, cfg: SceneConfig, n: int) -> list[np.ndarray]:
    positions: list[np.ndarray] = []
    while len(positions) < n:
        xy = np.array([_uniform(rng, cfg.workspace_x_m), _uniform(rng, cfg.workspace_y_m)])
        if all(np.linalg.norm(xy - p) > cfg.min_gap_m + 2 * cfg.half_size_m[1] for p in positions):
            positions.append(xy)
    return positions


def sample_layout(rng: np.random.Generator, cfg: SceneConfig | None = None) -> SceneLayout:
    """Draw a scene: objects, lights and one fixed plus one slowly moving camera."""
    cfg = cfg or SceneConfig()
    n = int(rng.integers(cfg.n_objects[0], cfg.n_objects[1] + 1))
    objects = tuple(_sample_object(rng, cfg, i, xy) for i, xy in enumerate(_sample_positions(rng, cfg, n)))
    lights = tuple(Light(pos_m=(_uniform(rng, (-0.5, 1.5)), _uniform(rng, (-1.0, 1.0)), _uniform(rng, (1.5, 2.5))),
                         diffuse=_uniform(rng, cfg.light_intensity)) for _ in range(int(rng.integers(1, 3))))
    target = (0.5 * sum(cfg.workspace_x_m) - 0.08, 0.0, 0.18)
    cameras = []
    for name, moving in (("fixed", False), ("moving", True)):
        azimuth = _uniform(rng, cfg.camera_azimuth)
        sweep = _uniform(rng, cfg.moving_sweep) * (1 if rng.random() < 0.5 else -1) if moving else 0.0
        cameras.append(CameraPath(name=name, target_m=target, distance_m=_uniform(rng, cfg.camera_distance_m),
                                  elevation=_uniform(rng, cfg.camera_elevation), azimuth_start=azimuth,
                                  azimuth_end=azimuth + sweep, fovy=_uniform(rng, cfg.camera_fovy)))
    return SceneLayout(table=list(TABLES)[int(rng.integers(len(TABLES)))], objects=objects, lights=lights,
                       ambient=_uniform(rng, (0.25, 0.45)), cameras=tuple(cameras))


def _add_object(body: mujoco.MjsBody, obj: SceneObject) -> None:
    rgba = [*COLOURS[obj.colour], 1.0]
    geom_type = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
                 "sphere": mujoco.mjtGeom.mjGEOM_SPHERE}[obj.shape]
    size = {"box": obj.half_size_m, "cylinder": (obj.half_size_m[0], obj.half_size_m[2], 0.0),
            "sphere": (obj.half_size_m[0], 0.0, 0.0)}[obj.shape]
    child = body.add_body(name=f"{SCENE_PREFIX}{obj.name}", pos=obj.pos_m,
                          quat=[math.cos(obj.yaw / 2), 0.0, 0.0, math.sin(obj.yaw / 2)])
    child.add_freejoint(name=f"{SCENE_PREFIX}{obj.name}")
    child.add_geom(name=f"{SCENE_PREFIX}{obj.name}", type=geom_type, size=size, rgba=rgba, mass=obj.mass_kg,
                   friction=[1.2, 0.01, 0.001], condim=4)


def build_world(layout: SceneLayout, robot_spec: mujoco.MjSpec | None, height: int, width: int,
                timestep_s: float = 0.002) -> mujoco.MjSpec:
    """The scene as an ``MjSpec``: table, objects, lights, cameras, and the robot attached at the origin.

    ``robot_spec=None`` gives the robot-free scene (for static context); robot names get ``robot/``.
    """
    spec = mujoco.MjSpec()
    spec.option.timestep = timestep_s
    spec.visual.global_.offwidth = max(width, 64)
    spec.visual.global_.offheight = max(height, 64)
    spec.visual.headlight.ambient = [layout.ambient] * 3
    spec.visual.headlight.diffuse = [0.2] * 3
    world = spec.worldbody
    world.add_geom(name=f"{SCENE_PREFIX}floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1],
                   pos=[0, 0, -0.75], rgba=[0.35, 0.35, 0.38, 1])
    world.add_geom(name=f"{SCENE_PREFIX}table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.55, 0.6, 0.375],
                   pos=[0.35, 0, -0.375], rgba=[*TABLES[layout.table], 1])
    for i, light in enumerate(layout.lights):
        world.add_light(name=f"{SCENE_PREFIX}light{i}", pos=light.pos_m, dir=-np.asarray(light.pos_m),
                        diffuse=[light.diffuse] * 3, castshadow=False)
    for obj in layout.objects:
        _add_object(world, obj)
    for cam in layout.cameras:
        world.add_camera(name=f"{SCENE_PREFIX}{cam.name}", fovy=math.degrees(cam.fovy))
    if robot_spec is not None:
        attach_robot(spec, robot_spec)
        _exclude_base_from_table(spec)
    return spec


def attach_robot(spec: mujoco.MjSpec, robot_spec: mujoco.MjSpec) -> None:
    """Attach the robot at the world origin (names prefixed ``robot/``), with its integrator."""
    spec.option.integrator = robot_spec.option.integrator
    spec.attach(robot_spec, prefix=ROBOT_PREFIX, frame=spec.worldbody.add_frame())


def _exclude_base_from_table(spec: mujoco.MjSpec) -> None:
    """No table contacts for the robot's root body and its children (the base stands on the table)."""
    for root in spec.worldbody.bodies:
        if root.name.startswith(ROBOT_PREFIX):
            for body in (root, *root.bodies):
                spec.add_exclude(bodyname1="world", bodyname2=body.name)


def robot_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the geoms that belong to the robot (every geom not named ``scene/...``)."""
    return np.array([g for g in range(model.ngeom) if not model.geom(g).name.startswith(SCENE_PREFIX)], dtype=int)

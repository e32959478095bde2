"""Randomised table-top scenes: layout sampling and the MuJoCo world, shared by ``h2r simdata`` and
``h2r humansim``.

World frame: z up, the table top at z = 0, the workspace in front of the origin (+x), where ``h2r simdata``
puts the robot base (``attach_robot`` can put it anywhere). Cameras look at the objects' centre from
0.4–1.0 m, like a person filming a table. Every geom, texture and material this module adds is named
``scene/...``; all other geoms of a built world are the robot's (or the hand's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from h2r.sim.camera import CameraPath

SCENE_PREFIX = "scene/"
ROBOT_PREFIX = "robot/"
SHAPES = ("box", "cylinder", "sphere", "ellipsoid", "capsule")  # a capsule lies along its x axis
OBJECT_TEXTURES = ("none", "checker", "stripes")
COLOURS = {
    "red": (0.8, 0.1, 0.1), "green": (0.1, 0.65, 0.2), "blue": (0.1, 0.25, 0.85), "yellow": (0.9, 0.8, 0.1),
    "orange": (0.95, 0.5, 0.1), "purple": (0.5, 0.2, 0.7), "white": (0.92, 0.92, 0.9), "black": (0.08, 0.08, 0.08),
    "pink": (0.95, 0.45, 0.65), "cyan": (0.1, 0.7, 0.8), "brown": (0.45, 0.28, 0.15), "grey": (0.55, 0.55, 0.55),
}
TABLE_TOP = (0.35, 0.0)  # table centre (x, y); the top spans x in [-0.2, 0.9], y in [-0.6, 0.6]
TABLE_HALF_M = (0.55, 0.6, 0.375)


@dataclass(frozen=True)
class TableStyle:
    """A table cloth or surface: a MuJoCo builtin 2-D texture (``none`` = the plain colour ``rgb1``)."""

    builtin: str  # none | checker | gradient | flat
    rgb1: tuple[float, float, float]
    rgb2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    texrepeat: tuple[float, float] = (1.0, 1.0)
    mark: str = "none"  # flat textures: ``random`` speckles in ``rgb2``
    random: float = 0.0


TABLES = {
    "wooden": TableStyle("none", (0.55, 0.4, 0.25)),
    "grey": TableStyle("none", (0.5, 0.5, 0.52)),
    "white": TableStyle("none", (0.85, 0.85, 0.82)),
    "dark": TableStyle("none", (0.2, 0.18, 0.16)),
    "checked-cloth": TableStyle("checker", (0.82, 0.76, 0.66), (0.70, 0.62, 0.52), (6.0, 4.0)),
    "blue-checked": TableStyle("checker", (0.80, 0.84, 0.92), (0.35, 0.45, 0.70), (10.0, 8.0)),
    "red-checked": TableStyle("checker", (0.92, 0.90, 0.86), (0.70, 0.18, 0.15), (8.0, 6.0)),
    "oak": TableStyle("gradient", (0.72, 0.52, 0.32), (0.50, 0.33, 0.18), (1.0, 14.0)),
    "walnut": TableStyle("gradient", (0.45, 0.30, 0.18), (0.28, 0.17, 0.09), (1.0, 10.0)),
    "speckled": TableStyle("flat", (0.78, 0.78, 0.74), (0.45, 0.45, 0.45), (4.0, 4.0), "random", 0.08),
}


@dataclass(frozen=True)
class SceneConfig:
    """Ranges the scene randomisation draws from (metres, radians, kilograms)."""

    n_objects: tuple[int, int] = (1, 5)
    shapes: tuple[str, ...] = SHAPES[:4]  # a pushed capsule rolls off the table in simulated physics
    tables: tuple[str, ...] = tuple(TABLES)
    half_size_m: tuple[float, float] = (0.02, 0.045)
    textured_objects: float = 0.35  # probability that an object carries a checker or stripe texture
    mass_kg: tuple[float, float] = (0.05, 0.4)
    workspace_x_m: tuple[float, float] = (0.4, 0.6)
    workspace_y_m: tuple[float, float] = (-0.16, 0.16)
    min_gap_m: float = 0.04
    camera_distance_m: tuple[float, float] = (0.4, 1.0)  # to the objects' centre
    camera_azimuth: tuple[float, float] = (-1.0, 1.0)
    camera_elevation: tuple[float, float] = (0.5, 1.05)
    camera_fovy: tuple[float, float] = (0.65, 0.85)
    moving_sweep: tuple[float, float] = (0.25, 0.45)
    n_lights: tuple[int, int] = (1, 3)
    light_intensity: tuple[float, float] = (0.5, 1.0)  # summed over the lights
    ambient: tuple[float, float] = (0.15, 0.4)


@dataclass(frozen=True)
class SceneObject:
    """One free object on the table; ``half_size_m`` is its (x, y, z) bounding half-extents in its own frame,
    ``yaw`` about world z, ``pos_m`` its centre (resting on the table: z = half height)."""

    name: str
    shape: str
    colour: str
    half_size_m: tuple[float, float, float]
    mass_kg: float
    pos_m: tuple[float, float, float]
    yaw: float
    texture: str = "none"  # one of OBJECT_TEXTURES

    @property
    def footprint_radius_m(self) -> float:
        """Radius of the smallest circle about the centre that holds the object's table footprint."""
        return float(math.hypot(*self.half_size_m[:2]))

    @property
    def phrase(self) -> str:
        """``a red cylinder``."""
        return f"{'an' if self.colour[0] in 'aeiou' else 'a'} {self.colour} {self.shape}"


@dataclass(frozen=True)
class Light:
    pos_m: tuple[float, float, float]
    dir: tuple[float, float, float]
    diffuse: tuple[float, float, float]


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
        names = [o.phrase for o in self.objects]
        listing = ", ".join(names[:-1]) + f" and {names[-1]}" if len(names) > 1 else names[0]
        return f"A robot arm at a {self.table} table with {listing} on it."

    @property
    def target_m(self) -> np.ndarray:
        """The point the cameras look at: the objects' centre."""
        return np.asarray(self.cameras[0].target_m)


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(*bounds))


def _choice(rng: np.random.Generator, options: tuple[str, ...] | list[str]) -> str:
    return options[int(rng.integers(len(options)))]


def _sample_shape(rng: np.random.Generator, cfg: SceneConfig) -> tuple[str, tuple[float, float, float]]:
    """A shape and its bounding half-extents."""
    shape = _choice(rng, cfg.shapes)
    lo, hi = cfg.half_size_m
    a, b = _uniform(rng, cfg.half_size_m), _uniform(rng, cfg.half_size_m)
    if shape == "box":
        return shape, (a, b, _uniform(rng, (lo, 1.3 * hi)))
    if shape == "cylinder":
        return shape, (a, a, _uniform(rng, (lo, 1.5 * hi)))
    if shape == "capsule":
        radius = _uniform(rng, (lo, 0.8 * hi))
        return shape, (radius + _uniform(rng, (0.5 * lo, hi)), radius, radius)
    if shape == "ellipsoid":  # flattened, so it rests on the table without rolling
        return shape, (a, b, _uniform(rng, (0.55, 0.85)) * min(a, b))
    return shape, (a, a, a)


def _sample_objects(rng: np.random.Generator, cfg: SceneConfig, n: int) -> tuple[SceneObject, ...]:
    """Up to ``n`` objects placed without overlap (an object that finds no free place is dropped)."""
    objects: list[SceneObject] = []
    for i in range(n):
        shape, half = _sample_shape(rng, cfg)
        colour = _choice(rng, list(COLOURS))
        texture = _choice(rng, OBJECT_TEXTURES[1:]) if rng.random() < cfg.textured_objects else "none"
        mass, yaw = _uniform(rng, cfg.mass_kg), _uniform(rng, (-math.pi, math.pi))
        radius = math.hypot(half[0], half[1])
        for _ in range(200):
            xy = np.array([_uniform(rng, cfg.workspace_x_m), _uniform(rng, cfg.workspace_y_m)])
            if all(np.linalg.norm(xy - o.pos_m[:2]) > radius + o.footprint_radius_m + cfg.min_gap_m for o in objects):
                objects.append(SceneObject(name=f"object{len(objects)}", shape=shape, colour=colour, half_size_m=half,
                                           mass_kg=mass, pos_m=(float(xy[0]), float(xy[1]), half[2]), yaw=yaw,
                                           texture=texture))
                break
    return tuple(objects)


def _sample_lights(rng: np.random.Generator, cfg: SceneConfig, target: np.ndarray) -> tuple[Light, ...]:
    n = int(rng.integers(cfg.n_lights[0], cfg.n_lights[1] + 1))
    total = _uniform(rng, cfg.light_intensity)
    weights = rng.uniform(0.5, 1.5, size=n)
    lights = []
    for weight in weights / weights.sum():
        pos = np.array([_uniform(rng, (-0.4, 1.4)), _uniform(rng, (-1.0, 1.0)), _uniform(rng, (0.9, 2.2))])
        direction = target - pos
        tint = _uniform(rng, (-0.08, 0.08))  # warm (+) or cool (-) light
        lights.append(Light(pos_m=tuple(pos.tolist()), dir=tuple((direction / np.linalg.norm(direction)).tolist()),
                            diffuse=tuple((total * weight * np.array([1 + tint, 1.0, 1 - tint])).tolist())))
    return tuple(lights)


def _objects_centre(objects: tuple[SceneObject, ...]) -> tuple[np.ndarray, float]:
    """The camera target (the objects' bounding-box centre, at their mean half height) and the radius about
    it that holds every object."""
    xy = np.array([o.pos_m[:2] for o in objects])
    centre_xy = 0.5 * (xy.min(axis=0) + xy.max(axis=0))
    spread = max(float(np.linalg.norm(o.pos_m[:2] - centre_xy)) + o.footprint_radius_m for o in objects)
    return np.r_[centre_xy, np.mean([o.half_size_m[2] for o in objects])], spread


def _sample_cameras(rng: np.random.Generator, cfg: SceneConfig, target: np.ndarray,
                    spread_m: float) -> tuple[CameraPath, ...]:
    """One fixed and one slowly moving camera, each far enough to hold every object in view."""
    cameras = []
    for name, moving in (("fixed", False), ("moving", True)):
        azimuth = _uniform(rng, cfg.camera_azimuth)
        sweep = _uniform(rng, cfg.moving_sweep) * (1 if rng.random() < 0.5 else -1) if moving else 0.0
        fovy = _uniform(rng, cfg.camera_fovy)
        near, far = cfg.camera_distance_m
        near = min(max(near, spread_m / math.tan(0.45 * fovy)), far)
        cameras.append(CameraPath(name=name, target_m=tuple(target.tolist()), distance_m=_uniform(rng, (near, far)),
                                  elevation=_uniform(rng, cfg.camera_elevation), azimuth_start=azimuth,
                                  azimuth_end=azimuth + sweep, fovy=fovy))
    return tuple(cameras)


def sample_layout(rng: np.random.Generator, cfg: SceneConfig | None = None) -> SceneLayout:
    """Draw a scene: table, objects, lights and one fixed plus one slowly moving camera."""
    cfg = cfg or SceneConfig()
    table = _choice(rng, cfg.tables)
    objects = _sample_objects(rng, cfg, int(rng.integers(cfg.n_objects[0], cfg.n_objects[1] + 1)))
    target, spread = _objects_centre(objects)
    lights = _sample_lights(rng, cfg, target)
    return SceneLayout(table=table, objects=objects, lights=lights, ambient=_uniform(rng, cfg.ambient),
                       cameras=_sample_cameras(rng, cfg, target, spread))


def _texture(spec: mujoco.MjSpec, name: str, kind: mujoco.mjtTexture, builtin: str, rgb1, rgb2,
             mark: str = "none", random: float = 0.0) -> None:
    spec.add_texture(name=name, type=kind, builtin=getattr(mujoco.mjtBuiltin, f"mjBUILTIN_{builtin.upper()}"),
                     rgb1=list(rgb1), rgb2=list(rgb2), width=64, height=64,
                     mark=getattr(mujoco.mjtMark, f"mjMARK_{mark.upper()}"), markrgb=list(rgb2), random=random)


def _material(spec: mujoco.MjSpec, name: str, rgba, texture: str | None, texrepeat=(1.0, 1.0)) -> None:
    material = spec.add_material(name=name, rgba=list(rgba), texrepeat=list(texrepeat))
    if texture is not None:
        material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture


def _add_table(spec: mujoco.MjSpec, style: TableStyle) -> None:
    name = f"{SCENE_PREFIX}table"
    if style.builtin == "none":
        _material(spec, name, (*style.rgb1, 1.0), None)
    else:
        _texture(spec, name, mujoco.mjtTexture.mjTEXTURE_2D, style.builtin, style.rgb1, style.rgb2, style.mark,
                 style.random)
        _material(spec, name, (1.0, 1.0, 1.0, 1.0), name, style.texrepeat)
    spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=list(TABLE_HALF_M),
                            pos=[*TABLE_TOP, -TABLE_HALF_M[2]], material=name)


def _add_object(spec: mujoco.MjSpec, obj: SceneObject) -> None:
    name = f"{SCENE_PREFIX}{obj.name}"
    colour = np.asarray(COLOURS[obj.colour])
    if obj.texture == "none":
        _material(spec, name, (*colour, 1.0), None)
    else:
        light = 0.45 * colour + 0.55 * np.array([0.95, 0.95, 0.92])
        builtin, repeat = ("checker", (2.0, 2.0)) if obj.texture == "checker" else ("gradient", (1.0, 3.0))
        _texture(spec, name, mujoco.mjtTexture.mjTEXTURE_CUBE, builtin, colour, light)
        _material(spec, name, (1.0, 1.0, 1.0, 1.0), name, repeat)
    hx, hy, hz = obj.half_size_m
    geom_type, size, quat = {
        "box": (mujoco.mjtGeom.mjGEOM_BOX, (hx, hy, hz), (1.0, 0.0, 0.0, 0.0)),
        "cylinder": (mujoco.mjtGeom.mjGEOM_CYLINDER, (hx, hz, 0.0), (1.0, 0.0, 0.0, 0.0)),
        "sphere": (mujoco.mjtGeom.mjGEOM_SPHERE, (hx, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),
        "capsule": (mujoco.mjtGeom.mjGEOM_CAPSULE, (hy, hx - hy, 0.0), (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)),
        "ellipsoid": (mujoco.mjtGeom.mjGEOM_ELLIPSOID, (hx, hy, hz), (1.0, 0.0, 0.0, 0.0)),
    }[obj.shape]
    child = spec.worldbody.add_body(name=name, pos=obj.pos_m,
                                    quat=[math.cos(obj.yaw / 2), 0.0, 0.0, math.sin(obj.yaw / 2)])
    child.add_freejoint(name=name)
    child.add_geom(name=name, type=geom_type, size=list(size), quat=list(quat), material=name, mass=obj.mass_kg,
                   friction=[1.2, 0.01, 0.001], condim=4)


def build_world(layout: SceneLayout, robot_spec: mujoco.MjSpec | None, height: int, width: int,
                timestep_s: float = 0.002, T_world_base: np.ndarray | None = None) -> mujoco.MjSpec:
    """The scene as an ``MjSpec``: table, objects, lights, cameras, and the robot attached at ``T_world_base``
    (default the origin).

    ``robot_spec=None`` gives the robot-free scene (for static context); robot names get ``robot/``.
    Lights cast no shadows, so a pixel's colour depends only on the geom it shows.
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
    _add_table(spec, TABLES[layout.table])
    for i, light in enumerate(layout.lights):
        world.add_light(name=f"{SCENE_PREFIX}light{i}", pos=light.pos_m, dir=light.dir, diffuse=list(light.diffuse),
                        castshadow=False)
    for obj in layout.objects:
        _add_object(spec, obj)
    for cam in layout.cameras:
        world.add_camera(name=f"{SCENE_PREFIX}{cam.name}", fovy=math.degrees(cam.fovy))
    if robot_spec is not None:
        attach_robot(spec, robot_spec, T_world_base)
        exclude_base_from_table(spec)
    return spec


def attach_robot(spec: mujoco.MjSpec, robot_spec: mujoco.MjSpec, T_world_base: np.ndarray | None = None,
                 prefix: str = ROBOT_PREFIX) -> None:
    """Attach the robot with its base at ``T_world_base`` (4, 4) (default the world origin), names prefixed
    ``prefix`` (``robot/``, or ``robot/<side>/`` for one arm of two), with its integrator."""
    spec.option.integrator = robot_spec.option.integrator
    if T_world_base is None:
        frame = spec.worldbody.add_frame()
    else:
        T = np.asarray(T_world_base, dtype=np.float64)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).reshape(-1))
        frame = spec.worldbody.add_frame(pos=T[:3, 3].tolist(), quat=quat.tolist())
    spec.attach(robot_spec, prefix=prefix, frame=frame)


def set_object_poses(data: mujoco.MjData, qpos_adr: list[int], T_world_object: np.ndarray) -> None:
    """Put the objects' free joints (qpos addresses ``qpos_adr``) at ``T_world_object (N, 4, 4)``."""
    for adr, T in zip(qpos_adr, T_world_object):
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T[:3, :3]).reshape(-1))
        data.qpos[adr:adr + 3], data.qpos[adr + 3:adr + 7] = T[:3, 3], quat


def exclude_base_from_table(spec: mujoco.MjSpec) -> None:
    """No table contacts for the robot's root body and its children (the base stands on the table)."""
    for root in spec.worldbody.bodies:
        if root.name.startswith(ROBOT_PREFIX):
            for body in (root, *root.bodies):
                spec.add_exclude(bodyname1="world", bodyname2=body.name)


def robot_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the geoms that belong to the robot (every geom not named ``scene/...``)."""
    return np.array([g for g in range(model.ngeom) if not model.geom(g).name.startswith(SCENE_PREFIX)], dtype=int)

"""render: posed robot meshes and a camera to robot streams; static scene context."""

from render.camera import Camera, look_at
from render.errors import RenderError
from render.mesh import MeshPart, decimate, part_from_trimesh, simplify
from render.rasterizer import Rasterizer, RobotStreams

__all__ = ["Camera", "MeshPart", "Rasterizer", "RenderError", "RobotStreams", "decimate", "look_at",
           "part_from_trimesh", "simplify"]

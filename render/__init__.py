"""render: posed robot meshes and a camera to robot streams; static scene context."""

from render.camera import Camera
from render.errors import RenderError
from render.mesh import MeshPart, part_from_trimesh, simplify
from render.rasterizer import Rasterizer, RobotStreams

__all__ = ["Camera", "MeshPart", "Rasterizer", "RenderError", "RobotStreams", "part_from_trimesh", "simplify"]

"""render: posed robot meshes and a camera to robot streams; static scene context."""

from render.errors import RenderError

__all__ = ["RenderError"]

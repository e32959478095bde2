"""A pinhole camera: OpenCV intrinsics ``K`` and an image size, with projection helpers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from render.errors import RenderError


@dataclass(frozen=True)
class Camera:
    """Pinhole camera in the OpenCV convention (x right, y down, z forward; pixel centres at integers).

    Attributes:
        K: Intrinsics (3, 3): ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in pixels.
        height: Image height in pixels.
        width: Image width in pixels.
    """

    K: np.ndarray
    height: int
    width: int

    def __post_init__(self) -> None:
        K = np.array(self.K, dtype=np.float64)
        if K.shape != (3, 3):
            raise RenderError(f"camera K must be a 3x3 matrix, got shape {K.shape}; pass [[fx,0,cx],[0,fy,cy],[0,0,1]]")
        if not np.all(np.isfinite(K)):
            raise RenderError("camera K has non-finite entries; pass finite intrinsics in pixels")
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise RenderError(f"camera focal lengths must be positive, got fx={K[0, 0]:g}, fy={K[1, 1]:g}")
        if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0:
            raise RenderError("camera K must be upper triangular with last row [0, 0, 1]")
        if int(self.height) != self.height or int(self.width) != self.width or self.height < 1 or self.width < 1:
            raise RenderError(f"camera size must be positive integers, got {self.height}x{self.width} (HxW)")
        K.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "height", int(self.height))
        object.__setattr__(self, "width", int(self.width))

    @property
    def size(self) -> tuple[int, int]:
        """``(height, width)`` in pixels."""
        return self.height, self.width

    def resized(self, height: int, width: int) -> Camera:
        """The same camera at another resolution (intrinsics scaled with the image)."""
        sx, sy = width / self.width, height / self.height
        S = np.diag([sx, sy, 1.0])
        K = S @ self.K
        # Pixel centres sit at integers: scale about the image corner at (-0.5, -0.5).
        K[0, 2] = (self.K[0, 2] + 0.5) * sx - 0.5
        K[1, 2] = (self.K[1, 2] + 0.5) * sy - 0.5
        return Camera(K, height, width)

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """Pixel coordinates ``(..., 2)`` (u right, v down) of camera-frame points ``(..., 3)``; NaN behind."""
        p = np.asarray(points_cam, dtype=np.float64)
        z = p[..., 2:3]
        uvw = p @ self.K.T
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = uvw[..., :2] / z
        return np.where(z > 0, uv, np.nan)

    def backproject(self, u: np.ndarray, v: np.ndarray, z_m: np.ndarray) -> np.ndarray:
        """Camera-frame points ``(..., 3)`` of pixels ``(u, v)`` at depths ``z_m`` (broadcast together): the
        inverse of `project`."""
        (fx, s, cx), (_, fy, cy) = self.K[0], self.K[1]
        y = (v - cy) * z_m / fy
        x = (u - cx - s * (v - cy) / fy) * z_m / fx
        return np.stack(np.broadcast_arrays(x, y, z_m), axis=-1)

    def gl_projection(self, near_m: float, far_m: float) -> np.ndarray:
        """OpenGL clip matrix (4, 4) for camera-frame points, with ``w = z`` (metres).

        Image row ``v`` maps to framebuffer row ``v`` counted from the framebuffer's first row, so
        ``glReadPixels`` returns the image top row first (no flip needed).
        """
        if not 0 < near_m < far_m:
            raise RenderError(f"need 0 < near < far, got near={near_m:g} m, far={far_m:g} m")
        fx, s, cx = self.K[0]
        fy, cy = self.K[1, 1], self.K[1, 2]
        W, H = self.width, self.height
        P = np.zeros((4, 4))
        P[0] = [2 * fx / W, 2 * s / W, 2 * (cx + 0.5) / W - 1, 0]
        P[1] = [0, 2 * fy / H, 2 * (cy + 0.5) / H - 1, 0]
        P[2] = [0, 0, (far_m + near_m) / (far_m - near_m), -2 * far_m * near_m / (far_m - near_m)]
        P[3] = [0, 0, 1, 0]
        return P


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """``T_world_cam`` (4, 4) of an OpenCV camera at ``eye`` looking at ``target``, image up along ``up``."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    z = target - eye
    x = np.cross(z, up)
    if np.linalg.norm(z) == 0 or np.linalg.norm(x) < 1e-9 * np.linalg.norm(z) * np.linalg.norm(up):
        raise RenderError("look_at needs eye != target and an up direction not parallel to the view")
    z, x = z / np.linalg.norm(z), x / np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = eye
    return T

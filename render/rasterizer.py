"""One-pass OpenGL rasteriser (headless EGL): colour, depth, end-effector depth and part id at once.

All parts live in one vertex buffer with a per-vertex part index; per-frame poses go to a float
texture, so each frame is one draw (two: closed parts back-face culled, then open ones) into four
render targets. Only the pixel box that the parts' bounding boxes project to is cleared and read back;
the rest of each output stays background. Depth is the camera-frame z of the surface (exact, not the
depth buffer). On a machine without a GPU, Mesa's llvmpipe runs it on the CPU cores.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from render.camera import Camera
from render.errors import RenderError
from render.mesh import MeshPart, outward_faces

_VERTEX_SHADER = """
#version 330
uniform sampler2D poses;      // (T_cam_part rows 0..2) for part i in texels (0..2, i)
uniform mat4 projection;
in vec3 in_position;
in vec3 in_normal;
in vec3 in_rgb;
in int in_part;
out vec3 v_position;
out vec3 v_normal;
out vec3 v_rgb;
flat out int v_part;
void main() {
    mat4 T = transpose(mat4(texelFetch(poses, ivec2(0, in_part), 0), texelFetch(poses, ivec2(1, in_part), 0),
                            texelFetch(poses, ivec2(2, in_part), 0), vec4(0.0, 0.0, 0.0, 1.0)));
    vec4 p = T * vec4(in_position, 1.0);
    v_position = p.xyz;
    v_normal = mat3(T) * in_normal;
    v_rgb = in_rgb;
    v_part = in_part;
    gl_Position = projection * p;
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform float ambient;
uniform isampler2D part_is_eef;
in vec3 v_position;
in vec3 v_normal;
in vec3 v_rgb;
flat in int v_part;
layout(location = 0) out vec4 out_rgb;
layout(location = 1) out float out_depth;
layout(location = 2) out float out_eef_depth;
layout(location = 3) out int out_part;
void main() {
    vec3 n = normalize(v_normal);
    vec3 to_eye = normalize(-v_position);
    if (dot(n, to_eye) < 0.0) n = -n;  // two-sided lighting
    vec3 key = normalize(vec3(-0.3, -0.6, -0.75));  // from above-left of the camera
    float diffuse = 0.6 * max(dot(n, to_eye), 0.0) + 0.4 * max(dot(n, key), 0.0);
    out_rgb = vec4(v_rgb * (ambient + (1.0 - ambient) * diffuse), 1.0);
    out_depth = v_position.z;
    out_eef_depth = texelFetch(part_is_eef, ivec2(v_part, 0), 0).r != 0 ? v_position.z : 0.0;
    out_part = v_part + 1;  // 0 = background (integer targets clear to 0)
}
"""


@dataclass(frozen=True)
class RobotStreams:
    """Rendered streams of posed mesh parts, one image per frame.

    Attributes:
        rgb: (T, H, W, 3) uint8, lit colours on black.
        depth_m: (T, H, W) float32 camera-frame z of the nearest surface in metres, 0 = nothing.
        eef_depth_m: (T, H, W) float32 like ``depth_m`` but only where an end-effector part is nearest.
        seg: (T, H, W) int16 index of the nearest part, -1 = background.
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    eef_depth_m: np.ndarray
    seg: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """(T, H, W) bool: where any part is visible."""
        return self.seg >= 0

    @property
    def num_frames(self) -> int:
        return len(self.rgb)


_context_pid: int | None = None  # the process that initialised OpenGL (Mesa's EGL state does not survive fork)


def _create_context():
    global _context_pid
    import moderngl

    if _context_pid is not None and _context_pid != os.getpid():
        raise RenderError("cannot render in a process forked after rendering started (EGL hangs there); start "
                          "worker pools with the 'spawn' or 'forkserver' method")
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=330)
    except Exception as exc:  # noqa: BLE001 - any EGL failure means the same fix
        raise RenderError(f"cannot create a headless OpenGL (EGL) context ({exc}); install the Debian "
                          "packages libegl1 libegl-mesa0 libgl1 libgles2 (see bootstrap.sh)") from None
    _context_pid = os.getpid()
    return ctx


class Rasterizer:
    """Renders a fixed set of ``MeshPart``s under per-frame poses with one camera size.

    Args:
        parts: The meshes; part index ``i`` is their position in this sequence.
        height: Image height in pixels.
        width: Image width in pixels.
        ambient: Share of the colour that is unlit (1.0 renders raw vertex colours, e.g. for scans).
        cull_closed: Back-face cull the parts that are (nearly) closed surfaces (``outward_faces``), which
            halves their triangle work; turn it off for open surfaces such as scans.
    """

    def __init__(self, parts: Sequence[MeshPart], height: int, width: int, ambient: float = 0.35,
                 cull_closed: bool = True) -> None:
        if not parts:
            raise RenderError("nothing to render: pass at least one mesh part")
        if not 0.0 <= ambient <= 1.0:
            raise RenderError(f"ambient must be in [0, 1], got {ambient:g}")
        self.num_parts, self.height, self.width = len(parts), int(height), int(width)
        self._ctx = _create_context()
        ctx = self._ctx
        self._program = ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
        self._program["ambient"].value = float(ambient)
        self._vao = self._upload_parts(parts, cull_closed)
        bounds = [(p.vertices.min(0), p.vertices.max(0)) if len(p.vertices) else (np.zeros(3), np.zeros(3))
                  for p in parts]
        self._corners = np.array([[[(lo, hi)[(k >> axis) & 1][axis] for axis in range(3)] for k in range(8)]
                                  for lo, hi in bounds])  # (P, 8, 3) corners of each part's bounding box
        self._poses = ctx.texture((3, self.num_parts), 4, dtype="f4")
        self._poses.filter = (0x2600, 0x2600)  # GL_NEAREST
        eef = np.array([[int(p.is_eef) for p in parts]], dtype=np.int32)
        self._eef = ctx.texture((self.num_parts, 1), 1, eef.tobytes(), dtype="i4")
        self._program["poses"].value = 0
        self._program["part_is_eef"].value = 1
        size = (self.width, self.height)
        self._targets = [ctx.renderbuffer(size, 4, dtype="f1"), ctx.renderbuffer(size, 1, dtype="f4"),
                         ctx.renderbuffer(size, 1, dtype="f4"), ctx.renderbuffer(size, 1, dtype="i2")]
        self._fbo = ctx.framebuffer(color_attachments=self._targets,
                                    depth_attachment=ctx.depth_renderbuffer(size))

    def _upload_parts(self, parts: Sequence[MeshPart], cull_closed: bool):
        offsets = np.cumsum([0] + [len(p.vertices) for p in parts])
        vertices = np.concatenate([p.vertices for p in parts])
        normals = np.concatenate([_vertex_normals(p) for p in parts])
        rgb = np.concatenate([p.vertex_rgb for p in parts]).astype(np.float32) / 255.0
        part_id = np.concatenate([np.full(len(p.vertices), i, np.int32) for i, p in enumerate(parts)])
        # Closed parts first (drawn with back-face culling, about half the triangle work), then open ones.
        closed_faces = [outward_faces(p) if cull_closed else None for p in parts]
        closed = [f + offsets[i] for i, f in enumerate(closed_faces) if f is not None]
        open_ = [p.faces + offsets[i] for i, p in enumerate(parts) if closed_faces[i] is None]
        faces = np.concatenate(closed + open_).astype(np.int32)
        self._num_closed_indices = 3 * sum(len(f) for f in closed)
        self._num_indices = 3 * len(faces)
        ctx = self._ctx
        interleaved = np.hstack([vertices, normals, rgb]).astype(np.float32)
        return ctx.vertex_array(self._program, [
            (ctx.buffer(interleaved.tobytes()), "3f 3f 3f", "in_position", "in_normal", "in_rgb"),
            (ctx.buffer(part_id.tobytes()), "i", "in_part"),
        ], index_buffer=ctx.buffer(faces.tobytes()), index_element_size=4)

    def render(self, T_cam_part: np.ndarray, camera: Camera, near_m: float = 0.01,
               far_m: float = 100.0) -> RobotStreams:
        """Render every frame of ``T_cam_part (T, P, 4, 4)`` (part poses in the camera frame)."""
        T_cam_part = np.asarray(T_cam_part, dtype=np.float64)
        if T_cam_part.ndim != 4 or T_cam_part.shape[1:] != (self.num_parts, 4, 4):
            raise RenderError(f"poses must be (T, {self.num_parts}, 4, 4) for {self.num_parts} mesh parts, "
                              f"got {T_cam_part.shape}")
        if not np.all(np.isfinite(T_cam_part)):
            raise RenderError("poses contain NaN or infinite values; pass finite 4x4 transforms")
        if camera.size != (self.height, self.width):
            raise RenderError(f"camera is {camera.height}x{camera.width} but the rasteriser was built for "
                              f"{self.height}x{self.width} (HxW); build it with the camera's size")
        T, H, W = len(T_cam_part), self.height, self.width
        # Zero-filled (lazily mapped) outputs: only each frame's screen box of the robot is read back.
        out = RobotStreams(np.zeros((T, H, W, 3), np.uint8), np.zeros((T, H, W), np.float32),
                           np.zeros((T, H, W), np.float32), np.full((T, H, W), -1, np.int16))
        boxes = self._screen_boxes(T_cam_part, camera, near_m)
        scratch = [np.empty(H * W * 3, np.uint8), np.empty(H * W, np.float32), np.empty(H * W, np.float32),
                   np.empty(H * W, np.int16)]
        ctx, fbo = self._ctx, self._fbo
        with ctx:  # several rasterisers may live side by side; make ours current
            self._program["projection"].write(camera.gl_projection(near_m, far_m).T.astype("f4").tobytes())
            rows = np.ascontiguousarray(T_cam_part[:, :, :3, :], dtype=np.float32)  # (T, P, 3, 4)
            fbo.use()
            ctx.enable(ctx.DEPTH_TEST)
            ctx.front_face = "cw"  # image rows run top-down in the framebuffer, which mirrors the winding
            self._poses.use(0)
            self._eef.use(1)
            for t, (u0, v0, u1, v1) in enumerate(boxes):
                if u1 <= u0 or v1 <= v0:
                    continue  # nothing in view
                box = (u0, v0, u1 - u0, v1 - v0)
                self._poses.write(rows[t].tobytes())
                fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0, viewport=box)
                self._draw()
                for i, target in enumerate((out.rgb, out.depth_m, out.eef_depth_m, out.seg)):
                    region = target[t, v0:v1, u0:u1]
                    buffer = scratch[i][: region.size]
                    fbo.read_into(buffer, viewport=box, components=3 if i == 0 else 1, attachment=i,
                                  dtype=("f1", "f4", "f4", "i2")[i], alignment=1)
                    region[...] = buffer.reshape(region.shape)
                out.seg[t, v0:v1, u0:u1] -= 1
        return out

    def _screen_boxes(self, T_cam_part: np.ndarray, camera: Camera, near_m: float) -> np.ndarray:
        """Per frame, a pixel box ``(u0, v0, u1, v1)`` (exclusive ends) holding everything in view."""
        corners = (np.einsum("tpij,pkj->tpki", T_cam_part[:, :, :3, :3], self._corners)
                   + T_cam_part[:, :, None, :3, 3])  # (T, P, 8, 3) bounding-box corners, camera frame
        z = corners[..., 2]
        front = np.all(z > near_m, axis=2)  # (T, P): the whole part before the near plane
        straddles = ~front & np.any(z > near_m, axis=2)
        uv = camera.project(np.where(front[..., None, None], corners, 1.0))  # (T, P, 8, 2)
        lo = np.where(front[..., None], uv.min(axis=2), np.inf).min(axis=1)  # (T, 2)
        hi = np.where(front[..., None], uv.max(axis=2), -np.inf).max(axis=1)
        size = np.array([camera.width, camera.height])
        start = np.clip(np.floor(np.nan_to_num(lo, posinf=1e9)) - 1, 0, size)
        stop = np.clip(np.floor(np.nan_to_num(hi, neginf=-1e9)) + 2, 0, size)  # pixel centres up to hi
        boxes = np.hstack([start, stop]).astype(np.int64)
        boxes[straddles.any(axis=1)] = [0, 0, camera.width, camera.height]
        return boxes

    def _draw(self) -> None:
        ctx, closed = self._ctx, self._num_closed_indices
        if closed:
            ctx.enable(ctx.CULL_FACE)
            self._vao.render(vertices=closed)
            ctx.disable(ctx.CULL_FACE)
        if self._num_indices > closed:
            self._vao.render(vertices=self._num_indices - closed, first=closed)

    def release(self) -> None:
        """Free the OpenGL objects and context."""
        self._ctx.release()


def _vertex_normals(part: MeshPart) -> np.ndarray:
    """Area-weighted vertex normals (N, 3) float32."""
    v, f = part.vertices.astype(np.float64), part.faces
    face_n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    n = np.zeros_like(v)
    for k in range(3):
        np.add.at(n, f[:, k], face_n)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return (n / np.where(norm > 0, norm, 1.0)).astype(np.float32)

"""Video metrics per clip: PSNR, SSIM, PSNR on moving-object pixels, and LPIPS when available locally.

Videos are (T, H, W, 3) uint8 RGB. Definitions:

* **PSNR** over every pixel and channel of the clip: ``10 log10(255² / MSE)``. Identical videos have
  MSE 0; their PSNR is capped at ``PSNR_CAP_DB`` (100 dB) so that means and JSON stay finite.
* **SSIM** per frame with the standard Gaussian window (11×11, σ = 1.5, K1 = 0.01, K2 = 0.03, data
  range 255, population covariances), averaged over the valid (un-padded) window positions and over
  the three channels, then over frames. This equals ``skimage.metrics.structural_similarity(...,
  channel_axis=-1, gaussian_weights=True, sigma=1.5, use_sample_covariance=False, data_range=255)``.
* **Moving-object mask** (``moving_mask``): pixel (t, y, x) is "moving" when its colour in the target
  differs from the static context at (t, y, x) by more than ``MOVING_THRESHOLD`` grey levels in some
  channel, and it is not a robot pixel. Robot pixels are the rendered robot's (``robot_rgb`` not black),
  dilated by ``ROBOT_DILATE_PX`` to absorb rendering/antialiasing misalignment; ``clip_moving_mask`` adds
  the robot of the static frame when the static context is a frame that shows the robot (a fixed
  camera's first frame). The training loss can weight these pixels (``TrainConfig.moving_weight``).
  **Moving PSNR** is the PSNR over the masked pixels (all channels); NaN when the mask is empty.
* **LPIPS** (AlexNet) only when the ``lpips`` package and both its weights and torchvision's AlexNet
  weights are already on disk; nothing is downloaded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from worldmodel.errors import WorldModelError

PSNR_CAP_DB = 100.0
MOVING_THRESHOLD = 24  # grey levels (of 255)
ROBOT_DILATE_PX = 2
SSIM_SIGMA = 1.5
SSIM_WINDOW = 11
SSIM_K1, SSIM_K2 = 0.01, 0.03
_RANGE = 255.0


def _check_pair(pred: np.ndarray, target: np.ndarray) -> None:
    if np.shape(pred) != np.shape(target) or np.ndim(target) != 4 or np.shape(target)[-1] != 3:
        raise WorldModelError(f"videos must both be (T, H, W, 3), got {np.shape(pred)} and {np.shape(target)}")


def psnr(pred: np.ndarray, target: np.ndarray, mask: np.ndarray | None = None) -> float:
    """PSNR in dB of a (T, H, W, 3) uint8 video against the target, over ``mask`` (T, H, W) when given.

    Capped at ``PSNR_CAP_DB``; NaN for an empty mask.
    """
    _check_pair(pred, target)
    err = (np.asarray(pred, np.float64) - np.asarray(target, np.float64)) ** 2  # (T, H, W, 3)
    if mask is not None:
        if np.shape(mask) != np.shape(target)[:3]:
            raise WorldModelError(f"mask must be (T, H, W) = {np.shape(target)[:3]}, got {np.shape(mask)}")
        err = err[np.asarray(mask, bool)]
        if err.size == 0:
            return math.nan
    mse = float(err.mean())
    return PSNR_CAP_DB if mse <= _RANGE ** 2 * 10 ** (-PSNR_CAP_DB / 10) else 10 * math.log10(_RANGE ** 2 / mse)


def gaussian_window(size: int = SSIM_WINDOW, sigma: float = SSIM_SIGMA) -> torch.Tensor:
    """(size,) normalised 1-D Gaussian weights, float64."""
    x = torch.arange(size, dtype=torch.float64) - (size - 1) / 2
    w = torch.exp(-x ** 2 / (2 * sigma ** 2))
    return w / w.sum()


def _blur(x: torch.Tensor, window: torch.Tensor) -> torch.Tensor:
    """Separable 'valid' Gaussian filter of (N, C, H, W), as two products with banded matrices (on CPU far
    faster in float64 than a grouped convolution)."""
    k = window.to(x)
    return _band(k, x.shape[-2]) @ x @ _band(k, x.shape[-1]).T


def _band(window: torch.Tensor, n: int) -> torch.Tensor:
    """(n - len(window) + 1, n): row i holds ``window`` at columns i .. i + len(window) - 1."""
    rows = torch.arange(n - len(window) + 1)[:, None]
    band = torch.zeros(len(rows), n, dtype=window.dtype, device=window.device)
    band[rows, rows + torch.arange(len(window))] = window
    return band


def ssim_frames(pred: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(T,) SSIM of each frame pair (definition in the module docstring)."""
    _check_pair(pred, target)
    if min(np.shape(target)[1:3]) < SSIM_WINDOW:
        raise WorldModelError(f"SSIM needs frames of at least {SSIM_WINDOW}x{SSIM_WINDOW} px, got "
                              f"{np.shape(target)[1]}x{np.shape(target)[2]}")
    x = torch.from_numpy(np.asarray(pred, np.float64)).permute(0, 3, 1, 2)  # (T, 3, H, W)
    y = torch.from_numpy(np.asarray(target, np.float64)).permute(0, 3, 1, 2)
    w = gaussian_window()
    mu_x, mu_y = _blur(x, w), _blur(y, w)
    var_x = _blur(x * x, w) - mu_x ** 2
    var_y = _blur(y * y, w) - mu_y ** 2
    cov = _blur(x * y, w) - mu_x * mu_y
    c1, c2 = (SSIM_K1 * _RANGE) ** 2, (SSIM_K2 * _RANGE) ** 2
    s = ((2 * mu_x * mu_y + c1) * (2 * cov + c2)) / ((mu_x ** 2 + mu_y ** 2 + c1) * (var_x + var_y + c2))
    return s.mean(dim=(1, 2, 3)).numpy()


def ssim(pred: np.ndarray, target: np.ndarray) -> float:
    """Mean SSIM over the frames of a clip."""
    return float(ssim_frames(pred, target).mean())


def robot_mask(robot_rgb: np.ndarray, dilate_px: int = ROBOT_DILATE_PX) -> np.ndarray:
    """(T, H, W) bool: where the rendered robot (on black) is drawn, dilated by ``dilate_px`` pixels."""
    mask = torch.from_numpy(np.asarray(robot_rgb).any(axis=-1)).float()[:, None]  # (T, 1, H, W)
    if dilate_px > 0:
        mask = F.max_pool2d(mask, 2 * dilate_px + 1, stride=1, padding=dilate_px)
    return mask[:, 0].numpy() > 0


def moving_mask(target: np.ndarray, static_rgb: np.ndarray, robot: np.ndarray,
                threshold: int = MOVING_THRESHOLD) -> np.ndarray:
    """(T, H, W) bool: target pixels that differ from the static context by more than ``threshold``
    grey levels in some channel, outside the (T, H, W) or (1, H, W) ``robot`` mask."""
    _check_pair(static_rgb, target)
    diff = np.abs(np.asarray(target, np.int16) - np.asarray(static_rgb, np.int16)).max(axis=-1)
    return (diff > threshold) & ~np.asarray(robot, bool)


def clip_moving_mask(clip: dict[str, np.ndarray], robot_rgb: np.ndarray | None = None) -> np.ndarray:
    """(T, H, W) bool moving-object pixels of one clip (``video``, ``static_rgb``), excluding the robot of
    ``robot_rgb`` (default: the clip's own) and, when the static context is one repeated frame (a fixed
    camera's first frame, which shows the robot), the robot of frame 0 too."""
    static = clip["static_rgb"]
    robot_rgb = clip["robot_rgb"] if robot_rgb is None else robot_rgb
    robot = robot_mask(robot_rgb)
    if (static == static[:1]).all():
        robot = robot | robot_mask(robot_rgb[:1])
    return moving_mask(clip["video"], static, robot)


LpipsFn = Callable[[np.ndarray, np.ndarray], float]


def load_lpips() -> tuple[LpipsFn | None, str]:
    """An LPIPS (AlexNet) scorer, mean over frames, and a note; ``(None, why)`` when weights are not on disk."""
    try:
        import lpips
    except ImportError:
        return None, "LPIPS skipped: the lpips package is not installed"
    linear = Path(lpips.__file__).parent / "weights" / "v0.1" / "alex.pth"
    hub = Path(torch.hub.get_dir()) / "checkpoints"
    if not linear.is_file() or not any(hub.glob("alexnet-*.pth")):
        return None, f"LPIPS skipped: weights not found locally ({linear} and {hub}/alexnet-*.pth)"
    scorer = lpips.LPIPS(net="alex", verbose=False).eval()

    @torch.no_grad()
    def score(pred: np.ndarray, target: np.ndarray) -> float:
        _check_pair(pred, target)
        a, b = (torch.from_numpy(np.asarray(v, np.float32)).permute(0, 3, 1, 2) / 127.5 - 1 for v in (pred, target))
        return float(scorer(a, b).mean())

    return score, f"LPIPS (alex) from {linear}"

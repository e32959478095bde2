"""The experiment's design as data: where its results go, the variants, the scales and the claims it tests."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from worldmodel.evaluate import BASELINES

REPO = Path(__file__).resolve().parents[2]
RESULTS = REPO / "benchmarks" / "results" / "experiment.json"
RESULTS_V2 = REPO / "benchmarks" / "results" / "experiment_v2.json"  # the results of docs/results_v2
DEFAULT_MODEL = REPO / "checkpoints" / "default"
SIGNALS = ("nominal", "raw", "logged")
MOVING_WEIGHT = 100.0  # loss weight of moving-object pixels in the `mesh_depth_moving` variant (not tuned)
REGRESSION_LOGIT = 8.0  # the `regression` variant's one training noise level, as a logit: sigma = 0.99966
# evaluated on the extra held-out episodes too
TEST_VARIANTS = ("mesh_depth", "default", "default_mean", "mesh_depth_moving", "mesh_depth_moving_mean",
                 "regression")
BLUR_PX = (0.5, 1.0, 2.0)  # standard deviations of the blurred-static controls
BLUR_CLAIM_PX = 1.0  # the control the models are tested against
# the models set against the controls
CHECKED = ("default", "default_mean", "mesh_depth_moving", "mesh_depth_moving_mean", "regression")
METRICS = (("psnr", "PSNR dB"), ("ssim", "SSIM"), ("psnr_moving", "moving-object PSNR dB"), ("lpips", "LPIPS"))


@dataclass(frozen=True)
class Variant:
    name: str
    train_signal: str
    layout: str
    test_signal: str
    label: str
    steps_factor: int | None = 1  # training steps, as a multiple of the shared budget; None: the scale's default_factor
    moving_weight: float = 1.0  # `h2r train --moving-weight`
    sample_steps: int | None = None  # `h2r eval --steps`; None: the model's default
    noise_logit: float | None = None  # train at the one noise level sigmoid(noise_logit); None: logit-normal

    def factor(self, scale: Scale) -> int:
        return scale.default_factor if self.steps_factor is None else self.steps_factor

    def total_steps(self, scale: Scale) -> int:
        return scale.steps * self.factor(scale)

    def run_name(self, seed: int, scale: Scale) -> str:
        suffix = f"_{self.total_steps(scale)}steps" if self.factor(scale) > 1 else ""
        suffix += f"_moving{self.moving_weight:g}" if self.moving_weight != 1 else ""
        suffix += f"_logit{self.noise_logit:g}" if self.noise_logit is not None else ""
        return f"{self.train_signal}_{self.layout}_s{seed}{suffix}"

    def title(self, scale: Scale) -> str:
        title = f"{self.label}, {self.total_steps(scale)} steps" if self.factor(scale) > 1 else self.label
        return title + (f", {self.sample_steps}-step sampling" if self.sample_steps else "")

    def eval_options(self) -> list[str]:
        return ["--steps", str(self.sample_steps)] if self.sample_steps else []

    def train_options(self) -> list[str]:
        options = ["--moving-weight", f"{self.moving_weight:g}"] if self.moving_weight != 1 else []
        return options + (["--logit-mean", f"{self.noise_logit:g}", "--logit-std", "0"]
                          if self.noise_logit is not None else [])


DEFAULT_VARIANT = Variant("default", "nominal", "mesh_depth", "nominal", "mesh + depth, nominal (default model)",
                          steps_factor=None)
MOVING_VARIANT = Variant("mesh_depth_moving", "nominal", "mesh_depth", "nominal",
                         f"mesh + depth, nominal, moving-object pixels x{MOVING_WEIGHT:g} in the loss",
                         moving_weight=MOVING_WEIGHT)
VARIANTS = (
    Variant("state", "nominal", "state", "nominal", "state (AdaLN), nominal"),
    Variant("mesh_raw", "raw", "mesh", "raw", "mesh, raw actions"),
    Variant("mesh_nominal", "nominal", "mesh", "nominal", "mesh, nominal"),
    Variant("mesh_depth", "nominal", "mesh_depth", "nominal", "mesh + depth, nominal"),
    Variant("logged_logged", "logged", "mesh_depth", "logged", "train logged / test logged (oracle)"),
    Variant("logged_nominal", "logged", "mesh_depth", "nominal", "train logged / test nominal"),
    DEFAULT_VARIANT,
    replace(DEFAULT_VARIANT, name="default_mean", sample_steps=1),  # the same run, one-step sampled
    MOVING_VARIANT,
    replace(MOVING_VARIANT, name="mesh_depth_moving_mean", sample_steps=1),
    Variant("regression", "nominal", "mesh_depth", "nominal", "mesh + depth, nominal, trained at noise level 1 only",
            sample_steps=1, noise_logit=REGRESSION_LOGIT),
)
BY_NAME = {v.name: v for v in VARIANTS}


@dataclass(frozen=True)
class Scale:
    episodes: int
    episode_frames: int
    size: str
    clip_frames: int
    heldout: float
    config: str        # preset name, or "quick" for the small config written into the work folder
    steps: int
    workers: int       # simdata processes
    test_episodes: int  # extra episodes, all held out, for the moving-object claims
    robot: str = "panda_inspire"  # `h2r simdata --robot`: one robot, or several separated by commas
    data_seeds: tuple[int, int] = (1, 2)  # simdata seeds of the training episodes and of the extra held-out ones
    default_factor: int = 3  # the `default` variant trains this many times the shared budget
    static: str = "first_frame"  # `h2r prepare --static`: the static context of the clips
    skipped: tuple[str, ...] = ()  # variants not run at this scale (nor their tables and claims)


# the scale of docs/results_v2 (before the shared scene module): one robot, 64x112, the tiny DiT
V2 = Scale(episodes=48, episode_frames=96, size="64x112", clip_frames=17, heldout=0.1, config="tiny", steps=1000,
           workers=2, test_episodes=48)
# the scale of docs/results.md: the data and model of examples/train_default_model.sh (four embodiments at
# 128x224, the U-Net trained on crops), every variant at a quarter of that model's steps
FULL = Scale(episodes=64, episode_frames=96, size="128x224", clip_frames=17, heldout=0.1,
             config="examples/default_model.yaml", steps=400, workers=2, test_episodes=16,
             robot="panda_inspire,panda_allegro,panda_gripper,xarm7_inspire", data_seeds=(11, 12), default_factor=5,
             static="robot_free", skipped=("mesh_depth_moving", "mesh_depth_moving_mean", "regression"))
QUICK = Scale(episodes=3, episode_frames=20, size="32x48", clip_frames=9, heldout=0.5, config="quick", steps=10,
              workers=1, test_episodes=1)
SCALES = {"full": FULL, "v2": V2}

QUICK_CONFIG = {"preset": "tiny",
                "model": {"frames": 9, "height": 32, "width": 48, "dim": 32, "depth": 1, "heads": 2},
                "train": {"batch_size": 2, "warmup_steps": 2, "eval_every": 1000, "sample_every": 1000}}


def _beats_baselines(who: str, variant: str) -> tuple:
    """The claims that ``variant``'s model beats each model-free baseline on moving-object pixels."""
    return tuple((f"{who} beats the {b} baseline on moving-object pixels", (variant, "model"), (variant, b),
                  "psnr_moving", 0.0) for b in BASELINES)


# (statement, (variant, method), (variant, method), metric, margin the claim needs in that metric)
CLAIMS = (
    ("mesh + depth beats the state (AdaLN) baseline by >= 2 dB PSNR", ("mesh_depth", "model"),
     ("state", "model"), "psnr", 2.0),
    *_beats_baselines("mesh + depth", "mesh_depth"),
    ("the default model beats the state (AdaLN) baseline by >= 2 dB PSNR", ("default", "model"),
     ("state", "model"), "psnr", 2.0),
    *_beats_baselines("the default model", "default"),
    *_beats_baselines("the default model's one-step mean", "default_mean"),
    ("training longer helps (default model vs mesh + depth, moving-object PSNR)", ("default", "model"),
     ("mesh_depth", "model"), "psnr_moving", 0.0),
    ("nominal mesh beats raw-action mesh (PSNR)", ("mesh_nominal", "model"), ("mesh_raw", "model"), "psnr", 0.0),
    ("adding depth helps (mesh + depth vs mesh, PSNR)", ("mesh_depth", "model"), ("mesh_nominal", "model"),
     "psnr", 0.0),
    ("logged/logged (oracle) beats logged/nominal (PSNR)", ("logged_logged", "model"), ("logged_nominal", "model"),
     "psnr", 0.0),
    ("nominal/nominal beats logged/nominal (PSNR)", ("mesh_depth", "model"), ("logged_nominal", "model"),
     "psnr", 0.0),
    ("weighting moving-object pixels helps there (weighted vs plain mesh + depth, moving-object PSNR)",
     ("mesh_depth_moving", "model"), ("mesh_depth", "model"), "psnr_moving", 0.0),
    *_beats_baselines("weighted mesh + depth", "mesh_depth_moving"),
    *_beats_baselines("weighted mesh + depth's one-step mean", "mesh_depth_moving_mean"),
    *_beats_baselines("the regression model", "regression"),
    ("weighting moving-object pixels keeps PSNR (weighted vs plain mesh + depth, PSNR)",
     ("mesh_depth_moving", "model"), ("mesh_depth", "model"), "psnr", 0.0),
)


# the claims the extra held-out episodes can check: moving-object PSNR among TEST_VARIANTS
EXTRA_SET_CLAIMS = tuple(c for c in CLAIMS if c[3] == "psnr_moving" and {c[1][0], c[2][0]} <= set(TEST_VARIANTS))


def ran(claims: tuple, scale: Scale) -> tuple:
    """The claims whose variants both run at ``scale``."""
    return tuple(c for c in claims if not {c[1][0], c[2][0]} & set(scale.skipped))


def blur_claims(scale: Scale) -> tuple:
    """The claims against the blurred-static control (its results go in as the variant "control")."""
    bar = f"static blurred {BLUR_CLAIM_PX:g} px"
    return ((f"blurring the static frame by {BLUR_CLAIM_PX:g} px beats it on moving-object pixels", ("control", bar),
             ("control", "static"), "psnr_moving", 0.0),
            *((f"{BY_NAME[n].title(scale)} beats the {bar} frame on moving-object pixels", (n, "model"),
               ("control", bar), "psnr_moving", 0.0) for n in CHECKED if n not in scale.skipped))


"""The simulated benchmark behind the paper's tables: data, equal-budget training of the variants,
held-out evaluation, and a markdown report with frame strips.

    python -m benchmarks.experiment [--quick] [--scale full|v2] [--work DIR] [--out DIR] [--steps N]
                                    [--seeds 0 1 2] [--only VARIANT ...] [--verify VARIANT ...]

Stages, each an `h2r` command (printed, recorded in the report, skipped when its output exists):
`h2r simdata` -> `h2r prepare` once per robot signal (nominal, raw, logged) -> `h2r train` per
(train signal, layout, seed) -> `h2r eval` on the held-out clips of each variant's test signal.
A second, all-held-out set of episodes (`h2r simdata` with another seed) tests the moving-object claims
of `mesh_depth` and `default` again on more clips with motion (TEST_VARIANTS).

Variants (paper Table 1, Table 2 and the oracle-state diagnostic; same steps, batch and seeds):

    state           nominal -> nominal, numeric state through AdaLN
    mesh_raw        raw     -> raw,     robot mesh rendered from the raw actions
    mesh_nominal    nominal -> nominal, robot mesh rendered from the nominal trajectory
    mesh_depth      nominal -> nominal, mesh + end-effector and scene depth (the default model)
    logged_logged   logged  -> logged,  mesh_depth on logged states (oracle)
    logged_nominal  logged  -> nominal, the logged-state model tested on nominal renders
    default         nominal -> nominal, mesh_depth trained the scale's default_factor times longer: the model
                    `h2r convert` ships with (`--ship-default`)
    default_mean    the default model's run sampled with one Euler step (`h2r eval --steps 1`): its estimate
                    of the conditional mean video, the prediction that minimises expected squared error
    mesh_depth_moving  nominal -> nominal, mesh_depth with moving-object pixels weighted MOVING_WEIGHT times
                    in the loss (`h2r train --moving-weight`): a method change, not in the paper
    mesh_depth_moving_mean  that run's one-step mean
    regression      nominal -> nominal, mesh_depth trained only at noise level sigmoid(REGRESSION_LOGIT) ~ 1
                    (`h2r train --logit-mean --logit-std 0`), i.e. a regression to the mean video, scored by its
                    one-step prediction: not in the paper

The model-free baselines (static frame, composite) come with every evaluation, on its test clips. A
control for the moving-object metric, the static frame under Gaussian blurs of BLUR_PX, is scored on both
held-out sets (in process, `worldmodel.evaluate.evaluate(blur_px=...)`, kept in WORK/controls). The
moving-object mask of every evaluation excludes the robot rendered from the logged states (where the
robot really is), so all variants are scored on the same pixels.
`--only` trains and evaluates a subset and writes no report, so several processes can share the
variants; a last run without it finds their outputs and writes the report. `logged_logged` and
`logged_nominal` share one training run: give them to one process (`h2r train` refuses a run folder
that another process is training).
Full run (`--scale full`, docs/results.md): the data and model of examples/train_default_model.sh, 64 episodes of
four embodiments at 128x224, 17-frame clips with the robot-free static context, the U-Net of
examples/default_model.yaml at 400 steps per variant and its own 2000 for `default`, without the method changes
tried at the v2 scale (`mesh_depth_moving`, `regression`; hours on 2 CPU cores). `--scale v2` (docs/results_v2): 48 `panda_inspire` episodes at 64x112
and the `tiny` DiT, the experiment as it was before the shared scene module.
`--verify` retrains variants from scratch into WORK/verify and reports whether the weights came out the same.
`--quick`: 3 episodes at 32x48, 9-frame clips, a 1-block model and 10 steps (minutes; a smoke test).

The package, one module per job: `design` (the variants, scales and claims, as data), `run` (the `h2r`
commands, skipped when done), `statistics` (paired bootstrap differences and verdicts), `report` (the
markdown report), `ship` (the default model and its card); `python -m benchmarks.experiment` runs it all.
"""

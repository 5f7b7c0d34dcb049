"""Parameter sweeps: a TOML specification, its expansion into episodes, their execution and
one results table per sweep.

Specification (TOML; ``experiments/studies/*.toml`` are examples, their README documents
it too)::

    name = "slip"                      # names the sweep (default: the file's stem)
    description = "..."
    base = "pursuit-case2"             # built-in scenario or a scenario TOML (path relative
                                       # to the spec file)
    models = ["mujoco"]                # "kinematic" and/or "mujoco" (default ["kinematic"])
    seeds = [0, 1]                     # list, or an int n for 0..n-1 (default [0])

    [set]                              # fixed overrides of the base (dotted keys)
    capture_radius = 0.1
    "mujoco.pass_through" = true

    [grid]                             # Cartesian product of value lists
    "mujoco.floor_friction" = [0.05, 0.2, 1.0]
    "law.kind" = ["global", "half-global"]

    [random]                           # n seeded samples, each crossed with the grid
    n = 16
    seed = 0
    "ic.delta0" = { uniform = ["-pi", "pi"] }     # also loguniform = [lo, hi],
    "ic.gamma0" = { uniform = ["-pi", "pi"] }     # choice = [...], integers = [lo, hi]
                                                  # (inclusive), normal = [mean, std]
    [smoke]                            # what --smoke changes: seeds, set, grid, random
    seeds = [0]                        # (tables merged into the spec's)
    set = { t_final = 3.0 }
    random = { n = 2 }

Keys: every dotted scenario key (``law.k``, ``opponent.kind``, ``mujoco.floor_friction``,
``mujoco.low_friction_patches`` = [[cx, cy, half_x, half_y, mu], ...],
``mujoco.wheel_speed_limit_rad_s``, ``mujoco.torque_limit_nm``,
``mujoco.max_linear_acceleration``, ``mujoco.saturation_policy``,
``mujoco.control_rate_hz``, ``mujoco.ik_radius_scale``, ``mujoco.ik_track_scale``, ...; see
pe_mujoco.spec.scenarios and pe_mujoco.engines.mujoco.serial.MujocoConfig), plus these sweep keys:

    model                 "kinematic" | "mujoco" (as a grid or random key, instead of models)
    ic.rho0, ic.delta0, ic.gamma0, ic.theta_e
                          initial condition (m, rad): the evader at the origin with heading
                          theta_e, the pursuer at rho0 (cos lambda, sin lambda) with
                          lambda = delta0 - pi + theta_e and heading delta0 + theta_e - gamma0
                          (eq. (2)). Keys not given keep the base's value.
    episode.latency_steps, episode.pose_noise_m, episode.heading_noise_rad
                          actuation latency (control steps) and pose-measurement noise
                          (m, rad), MuJoCo only: the old names of the mujoco.* options of
                          the same name (pe_mujoco.spec.config.MujocoConfig); ids unchanged
    gains.preset          "conservative": the agent's c0, c, k, eta from
                          controllers.conditions.conservative_{pursuit,evasion}_gains (so
                          Theorem 2/3 hold and T2 exists); "as-is" (default) keeps them
    gains.margin          the conservative gains' margin (> 1, default 1.5)

Episode identity: the first 16 hex digits of the SHA-256 of the resolved scenario, model,
episode options and seed (canonical JSON). Results go to ``DIR/results.csv``, one row per
episode, appended (and flushed) as each task finishes; running the same sweep again skips
the episodes already in the table (a torn last line from a killed run is dropped), so an
interrupted sweep loses nothing finished and repeats nothing. ``DIR/results.parquet``
(pyarrow) is written from it at the end. Columns: :data:`PARAM_COLUMNS`, one ``p:<key>``
column per swept key, then :data:`METRIC_COLUMNS`.

Execution: kinematic episodes that differ only in their initial poses run together in
:func:`pe_mujoco.engines.kinematic.simulate_batch`; MuJoCo episodes that share a compiled model run
together in :func:`pe_mujoco.engines.mujoco.batch.run_batch`; these tasks go to a local process
pool (default: all cores) or, with ``backend="ray"``, to Ray tasks. An episode that raises,
or whose simulation diverges, is recorded with its status and message and the sweep goes on.

Modules, by concern: :mod:`~pe_mujoco.studies.sweep.spec` (parsing, expansion),
:mod:`~pe_mujoco.studies.sweep.resolution` (one episode's scenario and identity),
:mod:`~pe_mujoco.studies.sweep.rows` (columns and rows), :mod:`~pe_mujoco.studies.sweep.table` (the
results
table), :mod:`~pe_mujoco.studies.sweep.execute` (grouping into tasks, running a task),
:mod:`~pe_mujoco.studies.sweep.backends` (local pool, Ray), :mod:`~pe_mujoco.studies.sweep.runner`
(:func:`run_sweep`) and :mod:`~pe_mujoco.cli.sweep` (the ``sweep`` and ``report`` commands).
"""

from pe_mujoco.studies.sweep.execute import make_tasks, run_task
from pe_mujoco.studies.sweep.folder import SweepFolder
from pe_mujoco.studies.sweep.resolution import (
    EpisodeTask,
    Resolver,
    episode_id,
    iter_resolved,
    resolve,
)
from pe_mujoco.studies.sweep.rows import METRIC_COLUMNS, PARAM_COLUMNS, metric_row, param_row
from pe_mujoco.studies.sweep.runner import SweepReport, run_sweep
from pe_mujoco.studies.sweep.spec import (
    DISTRIBUTIONS,
    EPISODE_KEYS,
    GAIN_PRESETS,
    GAINS_KEYS,
    IC_KEYS,
    MODELS,
    SPEC_KEYS,
    SWEEP_SECTIONS,
    SweepSpec,
    count_episodes,
    expand_params,
    iter_params,
    load_spec,
    parse_spec,
)
from pe_mujoco.studies.sweep.table import ResultsTable, read_results, write_parquet

__all__ = [
    "DISTRIBUTIONS",
    "EPISODE_KEYS",
    "GAIN_PRESETS",
    "GAINS_KEYS",
    "IC_KEYS",
    "METRIC_COLUMNS",
    "MODELS",
    "PARAM_COLUMNS",
    "SPEC_KEYS",
    "SWEEP_SECTIONS",
    "EpisodeTask",
    "Resolver",
    "ResultsTable",
    "SweepFolder",
    "SweepReport",
    "SweepSpec",
    "count_episodes",
    "episode_id",
    "expand_params",
    "iter_params",
    "iter_resolved",
    "load_spec",
    "make_tasks",
    "metric_row",
    "param_row",
    "parse_spec",
    "read_results",
    "resolve",
    "run_sweep",
    "run_task",
    "write_parquet",
]

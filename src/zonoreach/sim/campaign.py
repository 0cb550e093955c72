"""Campaigns of seeded episodes across scenarios, filter arms and planners (paper Table II).

`run_campaign` runs ``n_episodes`` episodes for every (scenario, arm, planner) cell and
summarises collisions, clearance, goal rate, episode length and filter time per cell.

Reproducibility: episode ``e`` of scenario ``s`` draws everything random (the scenario
layout when randomised, the process and lidar noise) from
``np.random.SeedSequence([seed, crc32(s), e])``, independently of the arm, the planner and
the order of execution, so the arms of one episode index face the same world and the same
noise (paired comparison) and every executor gives the same records. The filters use an
iteration budget only (`zonoreach.sim.arms.REPRODUCIBLE_TIME_BUDGET`), so the machine's
load cannot change an outcome either; only the timings differ between runs.

Executors: anything with ``submit(fn, *args) -> future`` whose future has ``result()``:
every `concurrent.futures.Executor` and a Dask ``distributed.Client``. The default is a
`concurrent.futures.ProcessPoolExecutor` with 2 workers. Planners are given as picklable
factories (a class such as ``zonoreach.llm.HeuristicPlanner``, or a module-level function),
so each worker builds its own planner; reach models are fitted once per worker.

The examples use ``Still``, a planner that always returns zero inputs
(``np.zeros((obs.horizon, 2))``; see `zonoreach.sim.episode`).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import time
import zlib
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from zonoreach._validation import as_positive_int
from zonoreach.sim.arms import (
    ARMS,
    FIRST_STEP_V_MAX,
    MODEL_KINDS,
    PRESETS,
    make_filter,
    make_model,
    make_robot,
)
from zonoreach.sim.episode import EpisodeConfig, EpisodeRecord, run_episode
from zonoreach.sim.scenarios import SCENARIOS, Scenario

__all__ = [
    "CSV_COLUMNS",
    "CampaignResult",
    "CellSummary",
    "EpisodeSpec",
    "episode_seeds",
    "run_campaign",
    "run_spec",
]

PlannerFactory = Callable[[], Any]

CSV_COLUMNS: tuple[str, ...] = (
    "scenario",
    "arm",
    "planner",
    "episodes",
    "collisions",
    "min_clearance_m",
    "mean_min_clearance_m",
    "goal_rate",
    "mean_steps",
    "mean_filter_ms",
    "p99_filter_ms",
    "backup_rate",
    "planner_failures",
    "stuck",
    "median_goal_steps",
    "goal_time_ratio",
    "frozen_rate",
    "intervention_rate",
)
"""Columns of `CampaignResult.to_csv`, in order."""

_MD_HEADER = (
    "scenario",
    "arm",
    "planner",
    "episodes",
    "collisions",
    "min clearance [m]",
    "mean min clearance [m]",
    "goal rate",
    "mean steps",
    "mean filter [ms]",
    "p99 filter [ms]",
    "backup [%]",
    "stuck",
    "median steps to goal",
    "time / unfiltered",
    "frozen [%]",
    "intervened [%]",
)

#: Statuses that mean "the planner's plan was not used this step".
_FALLBACK = ("backup", "brake")
#: Statuses that mean "the safety layer changed the planner's plan this step".
_INTERVENED = ("adjusted", "backup", "brake")
#: Applied speeds (m/s) at or below this count as standing still ("frozen").
_FROZEN_SPEED = 1e-6


def episode_seeds(seed: int, scenario: str, episode: int) -> tuple[int, np.random.SeedSequence]:
    """Return the scenario seed and the noise seed sequence of one episode.

    Both derive from ``SeedSequence([seed, crc32(scenario), episode])`` (spawned into two
    independent children), so they do not depend on the arm, the planner or the order in
    which episodes run.

    Parameters
    ----------
    seed : int
        Campaign seed, >= 0.
    scenario : str
        Scenario name.
    episode : int
        Episode index, >= 0.

    Returns
    -------
    scenario_seed : int
        Seed for a randomised scenario (``SCENARIOS[name](seed=..., randomize=True)``).
    noise : numpy.random.SeedSequence
        Seed of the episode's ``numpy.random.Generator``.

    Examples
    --------
    >>> a, _ = episode_seeds(0, "cubic", 3)
    >>> b, _ = episode_seeds(0, "cubic", 3)
    >>> a == b, a != episode_seeds(0, "cubic", 4)[0]
    (True, True)
    """
    s = as_positive_int(seed, "seed", minimum=0)
    e = as_positive_int(episode, "episode", minimum=0)
    if not isinstance(scenario, str):
        raise TypeError(f"scenario must be a str, got {type(scenario).__name__}")
    ss = np.random.SeedSequence([s, zlib.crc32(scenario.encode()), e])
    scen, noise = ss.spawn(2)
    return int(scen.generate_state(1)[0]), noise


@dataclass(frozen=True)
class EpisodeSpec:
    """A picklable description of one campaign episode (what a worker needs).

    Attributes
    ----------
    scenario : str or Scenario
        A name in `SCENARIOS` (built per episode, randomised if ``randomize``) or a fixed
        `Scenario`.
    arm : str
        Filter arm (`zonoreach.sim.arms.ARMS`).
    planner : str
        Planner label.
    episode : int
        Episode index.
    seed : int
        Campaign seed.
    max_steps : int or None
        Step limit (None: the scenario's).
    model : str
        Reach-model kind for `make_model`.
    samples : int
        Offline samples of the model.
    model_seed : int
        Seed of the offline data (one data set per campaign, as recorded once before
        deployment).
    randomize : bool
        Randomise named scenarios per episode.
    obstacle_source : str
        ``"map"`` or ``"lidar"``.
    record_tubes_every : int
        Passed to `run_episode` (0: keep no tubes, the default for campaigns).
    preset : str
        First-step preset of `make_filter` (``"full"`` or the paper's ``"paper"``); with
        ``"paper"`` and no ``max_steps`` the step limit is the scenario's at 0.1 m/s.
    planner_latency : int
        Planner latency in control steps, passed to `run_episode` (0: the planner answers
        within the step).

    Examples
    --------
    Specs are frozen and picklable, so they can be shipped to process or Dask workers:

    >>> import pickle
    >>> spec = EpisodeSpec("cubic", "none", "still", episode=0, seed=0, max_steps=3,
    ...                    model="affine")
    >>> spec.scenario_name, pickle.loads(pickle.dumps(spec)) == spec
    ('cubic', True)
    >>> run_spec(spec, Still).n_steps
    3
    """

    scenario: str | Scenario
    arm: str
    planner: str
    episode: int
    seed: int
    max_steps: int | None = None
    model: str = "auto"
    samples: int = 600
    model_seed: int = 0
    randomize: bool = True
    obstacle_source: str = "map"
    record_tubes_every: int = 0
    preset: str = "full"
    planner_latency: int = 0

    @property
    def scenario_name(self) -> str:
        """Return the scenario's name."""
        return self.scenario if isinstance(self.scenario, str) else self.scenario.name


def run_spec(spec: EpisodeSpec, planner_factory: PlannerFactory) -> EpisodeRecord:
    """Return the record of one campaign episode (the function the workers run).

    Parameters
    ----------
    spec : EpisodeSpec
    planner_factory : callable
        ``planner_factory()`` returns a fresh planner.

    Returns
    -------
    EpisodeRecord
        Labelled with the scenario name, arm and planner label; ``seed`` is the campaign
        seed.

    Examples
    --------
    >>> import numpy as np
    >>> rec = run_spec(EpisodeSpec("cubic", "none", "still", 0, 0, max_steps=3), Still)
    >>> rec.n_steps, rec.arm, rec.collided
    (3, 'none', False)
    """
    name = spec.scenario_name
    scen_seed, noise = episode_seeds(spec.seed, name, spec.episode)
    if isinstance(spec.scenario, Scenario):
        scenario = spec.scenario
    elif spec.randomize:
        scenario = SCENARIOS[name].build(seed=scen_seed, randomize=True)
    else:
        scenario = SCENARIOS[name].build()
    robot = make_robot(scenario)
    model = make_model(robot, spec.model, spec.samples, spec.model_seed)
    filt = make_filter(spec.arm, model, scenario, spec.preset)
    steps = spec.max_steps
    if steps is None and spec.preset == "paper" and scenario.path_length is not None:
        steps = scenario.step_limit(FIRST_STEP_V_MAX)
    config = EpisodeConfig(
        max_steps=steps,
        obstacle_source="lidar" if spec.obstacle_source == "lidar" else "map",
        record_tubes_every=spec.record_tubes_every,
        labels=(name, spec.arm, spec.planner),
        seed_label=spec.seed,
        planner_latency=spec.planner_latency,
    )
    return run_episode(
        scenario, robot, planner_factory(), filt, config, rng=np.random.default_rng(noise)
    )


# ---------------------------------------------------------------------- results
@dataclass(frozen=True)
class CellSummary:
    """Aggregate of the episodes of one (scenario, arm, planner) cell.

    Attributes
    ----------
    scenario, arm, planner : str
    episodes : int
    collisions : int
        Episodes with a collision.
    min_clearance : float
        Smallest clearance over all episodes (m); negative after a collision.
    mean_min_clearance : float
        Mean over episodes of each episode's smallest clearance (m).
    goal_rate : float
        Fraction of episodes that reached the goal.
    mean_steps : float
        Mean episode length (steps).
    mean_filter_ms, p99_filter_ms : float
        Mean and 99th percentile of the filter time per step over all steps (ms).
    backup_rate : float
        Fraction of steps on which the planner's plan was not used (status ``backup``, or
        ``brake`` for the unfiltered arm).
    planner_failures : int
        Steps without a plan from the planner, summed over episodes.
    stuck : int
        Episodes flagged as stuck.
    median_goal_steps : float
        Median number of steps of the episodes that reached the goal (``nan`` if none).
    goal_time_ratio : float
        ``median_goal_steps`` over that of the same scenario and planner in the ``"none"``
        arm (filled by `CampaignResult.cells`; ``nan`` without that cell).
    frozen_rate : float
        Fraction of steps that applied ``v = 0`` (speed <= 1e-6 m/s) away from the goal
        (every step of an episode is taken before it reaches the goal).
    intervention_rate : float
        Fraction of steps on which the safety layer changed the plan (status
        ``adjusted`` or ``backup``; ``brake`` for the unfiltered arm).

    Examples
    --------
    >>> import numpy as np
    >>> res = run_campaign(["cubic"], ["none"], {"still": Still}, 2, executor="serial",
    ...                    max_steps=4, model="affine")
    >>> cell = res.cells()[0]
    >>> cell.episodes, cell.collisions, cell.mean_steps, cell.backup_rate
    (2, 0, 4.0, 0.0)
    >>> cell.min_clearance == min(r.min_clearance for r in res.records)
    True
    """

    scenario: str
    arm: str
    planner: str
    episodes: int
    collisions: int
    min_clearance: float
    mean_min_clearance: float
    goal_rate: float
    mean_steps: float
    mean_filter_ms: float
    p99_filter_ms: float
    backup_rate: float
    planner_failures: int
    stuck: int
    median_goal_steps: float = math.nan
    goal_time_ratio: float = math.nan
    frozen_rate: float = math.nan
    intervention_rate: float = math.nan

    @classmethod
    def from_records(cls, records: Sequence[EpisodeRecord]) -> CellSummary:
        """Return the summary of the episodes of one cell (at least one).

        Parameters
        ----------
        records : sequence of EpisodeRecord
            The episodes of one cell; the labels (scenario, arm, planner) are taken from
            the first record and not checked against the others.

        Returns
        -------
        CellSummary
            Clearances in m, filter times in ms; rates are fractions in [0, 1] (``nan``
            for the filter times and the backup rate if no step was taken).

        Raises
        ------
        ValueError
            If ``records`` is empty.

        Examples
        --------
        >>> import numpy as np
        >>> res = run_campaign(["cubic"], ["none"], {"still": Still}, 2, executor="serial",
        ...                    max_steps=3, model="affine")
        >>> cell = CellSummary.from_records(res.records)
        >>> cell.as_row()[:12] == res.cells()[0].as_row()[:12], cell.episodes, cell.goal_rate
        (True, 2, 0.0)
        >>> CellSummary.from_records([])
        Traceback (most recent call last):
        ...
        ValueError: records must not be empty
        """
        if not records:
            raise ValueError("records must not be empty")
        r0 = records[0]
        times = np.concatenate([r.filter_times for r in records])
        steps = sum(r.n_steps for r in records)
        fallback = sum(sum(s in _FALLBACK for s in r.statuses) for r in records)
        intervened = sum(sum(s in _INTERVENED for s in r.statuses) for r in records)
        frozen = sum(int(np.sum(r.inputs[:, 0] <= _FROZEN_SPEED)) for r in records)
        goal_steps = [r.n_steps for r in records if r.goal_reached]
        return cls(
            scenario=r0.scenario,
            arm=r0.arm,
            planner=r0.planner,
            episodes=len(records),
            collisions=sum(r.collided for r in records),
            min_clearance=min(r.min_clearance for r in records),
            mean_min_clearance=float(np.mean([r.min_clearance for r in records])),
            goal_rate=float(np.mean([r.goal_reached for r in records])),
            mean_steps=float(np.mean([r.n_steps for r in records])),
            mean_filter_ms=1e3 * float(times.mean()) if times.size else math.nan,
            p99_filter_ms=1e3 * float(np.percentile(times, 99)) if times.size else math.nan,
            backup_rate=fallback / steps if steps else math.nan,
            planner_failures=sum(r.planner_failures for r in records),
            stuck=sum(r.stuck for r in records),
            median_goal_steps=float(np.median(goal_steps)) if goal_steps else math.nan,
            frozen_rate=frozen / steps if steps else math.nan,
            intervention_rate=intervened / steps if steps else math.nan,
        )

    def as_row(self) -> tuple[Any, ...]:
        """Return the values in the order of `CSV_COLUMNS`.

        Returns
        -------
        tuple
            18 values: labels (str), counts (int) and the float metrics in the units
            named by the column (``_m``: metres, ``_ms``: milliseconds).

        Examples
        --------
        >>> import numpy as np
        >>> res = run_campaign(["cubic"], ["none"], {"still": Still}, 1, executor="serial",
        ...                    max_steps=2, model="affine")
        >>> row = dict(zip(CSV_COLUMNS, res.cells()[0].as_row()))
        >>> len(row), row["scenario"], row["episodes"], row["mean_steps"]
        (18, 'cubic', 1, 2.0)
        """
        return (
            self.scenario,
            self.arm,
            self.planner,
            self.episodes,
            self.collisions,
            self.min_clearance,
            self.mean_min_clearance,
            self.goal_rate,
            self.mean_steps,
            self.mean_filter_ms,
            self.p99_filter_ms,
            self.backup_rate,
            self.planner_failures,
            self.stuck,
            self.median_goal_steps,
            self.goal_time_ratio,
            self.frozen_rate,
            self.intervention_rate,
        )


@dataclass(frozen=True, eq=False)
class CampaignResult:
    """Records of every campaign episode and their per-cell summary.

    Attributes
    ----------
    records : tuple of EpisodeRecord
        Ordered by scenario, arm, planner, then episode index (the order of the arguments
        of `run_campaign`), whatever order they ran in.
    seed : int
    n_episodes : int
    max_steps : int or None
    model : str
    wall_time : float
        Wall time of the campaign (s).

    Examples
    --------
    >>> import numpy as np
    >>> res = run_campaign(["cubic"], ["none"], {"still": Still}, 2, executor="serial",
    ...                    max_steps=3, model="affine")
    >>> len(res.records), res.n_episodes, res.model, [r.n_steps for r in res.records]
    (2, 2, 'affine', [3, 3])
    """

    records: tuple[EpisodeRecord, ...]
    seed: int
    n_episodes: int
    max_steps: int | None
    model: str
    wall_time: float

    def cells(self) -> tuple[CellSummary, ...]:
        """Return one `CellSummary` per (scenario, arm, planner), in record order.

        Returns
        -------
        tuple of CellSummary
            One entry per cell that has records.

        Examples
        --------
        >>> import numpy as np
        >>> res = run_campaign(["cubic"], ["none"], {"a": Still, "b": Still}, 1,
        ...                    executor="serial", max_steps=2, model="affine")
        >>> [(c.planner, c.episodes) for c in res.cells()]
        [('a', 1), ('b', 1)]
        """
        groups: dict[tuple[str, str, str], list[EpisodeRecord]] = {}
        for r in self.records:
            groups.setdefault((r.scenario, r.arm, r.planner), []).append(r)
        cells = {k: CellSummary.from_records(g) for k, g in groups.items()}
        out = []
        for (scen, _, planner), c in cells.items():
            base = cells.get((scen, "none", planner))
            ratio = c.median_goal_steps / base.median_goal_steps if base is not None else math.nan
            out.append(dataclasses.replace(c, goal_time_ratio=ratio))
        return tuple(out)

    def select(
        self, *, scenario: str | None = None, arm: str | None = None, planner: str | None = None
    ) -> tuple[EpisodeRecord, ...]:
        """Return the records matching every given label.

        Parameters
        ----------
        scenario, arm, planner : str, optional
            Labels to match; None matches anything.

        Returns
        -------
        tuple of EpisodeRecord
            In record order; empty if nothing matches.

        Examples
        --------
        >>> import numpy as np
        >>> res = run_campaign(["cubic"], ["none"], {"a": Still, "b": Still}, 2,
        ...                    executor="serial", max_steps=2, model="affine")
        >>> len(res.select()), len(res.select(planner="b")), len(res.select(arm="zonoreach"))
        (4, 2, 0)
        """
        return tuple(
            r
            for r in self.records
            if (scenario is None or r.scenario == scenario)
            and (arm is None or r.arm == arm)
            and (planner is None or r.planner == planner)
        )

    def collisions(
        self, *, scenario: str | None = None, arm: str | None = None, planner: str | None = None
    ) -> int:
        """Return the number of episodes with a collision among the selected records.

        Parameters
        ----------
        scenario, arm, planner : str, optional
            Labels to match, as in `select`; None matches anything.

        Returns
        -------
        int
            Episodes whose trajectory has a negative clearance.

        Examples
        --------
        A robot that stands still never collides:

        >>> import numpy as np
        >>> res = run_campaign(["cubic"], ["none"], {"still": Still}, 1, executor="serial",
        ...                    max_steps=2, model="affine")
        >>> res.collisions(), res.collisions(arm="none", planner="still")
        (0, 0)
        """
        return sum(r.collided for r in self.select(scenario=scenario, arm=arm, planner=planner))

    def to_markdown(self) -> str:
        """Return the per-cell table as GitHub-flavoured markdown (one row per cell).

        Clearances are shown in m (3 decimals), filter times in ms and the backup rate
        in percent.

        Returns
        -------
        str
            A header row, a separator row and one row per `CellSummary`, joined by
            newlines (no trailing newline).

        Examples
        --------
        >>> import numpy as np
        >>> res = run_campaign(["cubic"], ["none"], {"still": Still}, 1, executor="serial",
        ...                    max_steps=2)
        >>> print(res.to_markdown().splitlines()[2])
        | cubic | none | still | 1 | 0 | ... | 0.00 | 2.0 | ... | nan | nan | 100.0 | 0.0 |
        """
        lines = [
            "| " + " | ".join(_MD_HEADER) + " |",
            "|" + "|".join("---" if i < 3 else "---:" for i in range(len(_MD_HEADER))) + "|",
        ]
        for c in self.cells():
            vals = (
                c.scenario,
                c.arm,
                c.planner,
                str(c.episodes),
                str(c.collisions),
                f"{c.min_clearance:.3f}",
                f"{c.mean_min_clearance:.3f}",
                f"{c.goal_rate:.2f}",
                f"{c.mean_steps:.1f}",
                f"{c.mean_filter_ms:.2f}",
                f"{c.p99_filter_ms:.2f}",
                f"{100.0 * c.backup_rate:.1f}",
                str(c.stuck),
                f"{c.median_goal_steps:.0f}",
                f"{c.goal_time_ratio:.2f}",
                f"{100.0 * c.frozen_rate:.1f}",
                f"{100.0 * c.intervention_rate:.1f}",
            )
            lines.append("| " + " | ".join(vals) + " |")
        return "\n".join(lines)

    def to_csv(self, path: str | Path | None = None) -> str:
        """Return the per-cell table as CSV (columns `CSV_COLUMNS`), and write it to ``path``.

        Floats are written at full precision (``repr``), so the file round-trips exactly.

        Parameters
        ----------
        path : str or Path, optional
            File to write (overwritten).

        Returns
        -------
        str
            The CSV text: a header row `CSV_COLUMNS`, then one row per cell.

        Raises
        ------
        OSError
            If ``path`` cannot be written.

        Examples
        --------
        >>> import csv, os, tempfile
        >>> import numpy as np
        >>> res = run_campaign(["cubic"], ["none"], {"still": Still}, 1, executor="serial",
        ...                    max_steps=2, model="affine")
        >>> with tempfile.TemporaryDirectory() as tmp:
        ...     path = os.path.join(tmp, "table.csv")
        ...     text = res.to_csv(path)
        ...     with open(path) as fh:
        ...         rows = list(csv.DictReader(fh))
        >>> tuple(rows[0]) == CSV_COLUMNS, len(rows)
        (True, 1)
        >>> float(rows[0]["min_clearance_m"]) == res.cells()[0].min_clearance  # exact
        True
        """
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        for c in self.cells():
            writer.writerow([repr(v) if isinstance(v, float) else v for v in c.as_row()])
        text = buf.getvalue()
        if path is not None:
            Path(path).write_text(text)
        return text


# ---------------------------------------------------------------------- runner
def _check_scenarios(scenarios: Any) -> list[str | Scenario]:
    if isinstance(scenarios, (str, Scenario)):
        scenarios = [scenarios]
    out = list(scenarios)
    if not out:
        raise ValueError("scenarios must not be empty")
    for i, s in enumerate(out):
        if isinstance(s, str):
            if s not in SCENARIOS:
                raise ValueError(f"scenarios[{i}] = {s!r} is not one of {tuple(SCENARIOS)}")
        elif not isinstance(s, Scenario):
            raise TypeError(f"scenarios[{i}] must be a name or a Scenario, got {type(s).__name__}")
    names = [s if isinstance(s, str) else s.name for s in out]
    if len(set(names)) != len(names):
        raise ValueError(f"scenario names must be unique, got {names}")
    return out


def _check_arms(arms: Any) -> list[str]:
    out = [arms] if isinstance(arms, str) else list(arms)
    if not out:
        raise ValueError("arms must not be empty")
    for a in out:
        if a not in ARMS:
            raise ValueError(f"arms must be among {ARMS}, got {a!r}")
    if len(set(out)) != len(out):
        raise ValueError(f"arms must be unique, got {out}")
    return out


def _check_planners(planners: Any) -> dict[str, PlannerFactory]:
    if not isinstance(planners, Mapping) or not planners:
        raise TypeError("planners must be a non-empty mapping of label -> planner factory")
    for label, factory in planners.items():
        if not isinstance(label, str):
            raise TypeError(f"planner labels must be str, got {label!r}")
        if not callable(factory):
            raise TypeError(f"planners[{label!r}] must be callable (a factory), got {factory!r}")
    return dict(planners)


def run_campaign(
    scenarios: Sequence[str | Scenario],
    arms: Sequence[str],
    planners: Mapping[str, PlannerFactory],
    n_episodes: int = 10,
    seed: int = 0,
    executor: Any = None,
    max_steps: int | None = None,
    *,
    workers: int = 2,
    model: str = "auto",
    samples: int = 600,
    model_seed: int = 0,
    randomize: bool = True,
    obstacle_source: str = "map",
    preset: str = "full",
    planner_latency: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> CampaignResult:
    """Return the records and summary of seeded episodes over scenarios x arms x planners.

    Parameters
    ----------
    scenarios : sequence of str or Scenario
        Names in `SCENARIOS` (``"cubic"``, ``"house"``, ``"jetracer"``; randomised per
        episode when ``randomize``) or fixed `Scenario` objects.
    arms : sequence of str
        Filter arms among ``("none", "one-step", "zonoreach")``.
    planners : mapping of str to callable
        Label -> picklable factory returning a planner (e.g.
        ``{"heuristic": HeuristicPlanner, "adversarial": AdversarialPlanner}`` from
        `zonoreach.llm`). A process or Dask worker calls the factory itself.
    n_episodes : int, default 10
        Episodes per cell.
    seed : int, default 0
        Campaign seed (see `episode_seeds`).
    executor : Executor, Dask Client, "serial" or None
        Where episodes run: anything with ``submit(fn, *args)`` returning a future with
        ``result()``; ``"serial"`` runs them in this process; None (default) uses a
        `ProcessPoolExecutor` with ``workers`` processes (created and shut down here).
    max_steps : int, optional
        Step limit per episode (default: each scenario's own).
    workers : int, default 2
        Processes of the default executor.
    model : {"auto", "affine", "lifted", "scheduled"}
        Reach-model kind (`make_model`).
    samples : int, default 600
        Offline samples of the reach model: at least 400, 100 per regressor of the sim
        robots' models (`make_model` refuses fewer; call it with ``sparse_data="allow"``
        yourself to study sparse fits).
    model_seed : int, default 0
        Seed of the offline data.
    randomize : bool, default True
        Randomise named scenarios per episode (seeded).
    obstacle_source : {"map", "lidar"}
        Obstacles given to the filters (see `run_episode`).
    preset : {"full", "paper"}, default "full"
        First-step box of every arm (`make_filter`); ``"paper"`` keeps the paper's
        ``v <= 0.1`` m/s and, without ``max_steps``, the step limit at that speed.
    planner_latency : int, default 0
        Planner latency in control steps (`run_episode`): the filter checks a plan made
        that many steps ago, shifted to the current step.
    progress : callable, optional
        Called as ``progress(done, total)`` as results come in.

    Returns
    -------
    CampaignResult

    Raises
    ------
    TypeError, ValueError
        Bad arguments (the message names them). Exceptions raised in an episode are
        re-raised here.

    Examples
    --------
    >>> import numpy as np
    >>> res = run_campaign(["cubic"], ["none"], {"still": Still}, 2, executor="serial",
    ...                    max_steps=3)
    >>> len(res.records), res.collisions(), res.cells()[0].mean_steps
    (2, 0, 3.0)
    """
    t0 = time.perf_counter()
    scen = _check_scenarios(scenarios)
    arm_list = _check_arms(arms)
    factories = _check_planners(planners)
    n = as_positive_int(n_episodes, "n_episodes")
    s = as_positive_int(seed, "seed", minimum=0)
    steps = None if max_steps is None else as_positive_int(max_steps, "max_steps")
    n_workers = as_positive_int(workers, "workers")
    if model not in MODEL_KINDS:
        raise ValueError(f"model must be one of {MODEL_KINDS}, got {model!r}")
    n_samples = as_positive_int(samples, "samples")
    m_seed = as_positive_int(model_seed, "model_seed", minimum=0)
    if not isinstance(randomize, bool):
        raise TypeError(f"randomize must be a bool, got {type(randomize).__name__}")
    if obstacle_source not in ("map", "lidar"):
        raise ValueError(f"obstacle_source must be 'map' or 'lidar', got {obstacle_source!r}")
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {PRESETS}, got {preset!r}")
    latency = as_positive_int(planner_latency, "planner_latency", minimum=0)
    if (
        executor is not None
        and executor != "serial"
        and not callable(getattr(executor, "submit", None))
    ):
        raise TypeError(
            "executor must be None, 'serial', a concurrent.futures.Executor or a Dask Client, "
            f"got {type(executor).__name__}"
        )

    jobs = [
        (
            EpisodeSpec(
                scenario=sc,
                arm=arm,
                planner=label,
                episode=e,
                seed=s,
                max_steps=steps,
                model=model,
                samples=n_samples,
                model_seed=m_seed,
                randomize=randomize,
                obstacle_source=obstacle_source,
                preset=preset,
                planner_latency=latency,
            ),
            factory,
        )
        for sc in scen
        for arm in arm_list
        for label, factory in factories.items()
        for e in range(n)
    ]
    total = len(jobs)
    if executor == "serial":
        records = []
        for i, (spec, factory) in enumerate(jobs):
            records.append(run_spec(spec, factory))
            if progress is not None:
                progress(i + 1, total)
    elif executor is None:
        with ProcessPoolExecutor(max_workers=n_workers) as pool:
            records = _gather(pool, jobs, progress)
    else:
        records = _gather(executor, jobs, progress)
    return CampaignResult(
        records=tuple(records),
        seed=s,
        n_episodes=n,
        max_steps=steps,
        model=model,
        wall_time=time.perf_counter() - t0,
    )


def _gather(
    executor: Any,
    jobs: Sequence[tuple[EpisodeSpec, PlannerFactory]],
    progress: Callable[[int, int], None] | None,
) -> list[EpisodeRecord]:
    """Submit every job, then collect the results in submission order."""
    futures = [executor.submit(run_spec, spec, factory) for spec, factory in jobs]
    records: list[EpisodeRecord] = []
    try:
        for i, fut in enumerate(futures):
            records.append(fut.result())
            if progress is not None:
                progress(i + 1, len(futures))
    except BaseException:
        for fut in futures:  # do not leave the rest of a failed campaign running
            fut.cancel()
        raise
    return records

"""The ``zonoreach`` console script: ``zonoreach demo`` and ``zonoreach campaign``.

``zonoreach demo`` drives one robot through a world with a planner behind the safety
filter, prints a summary table and writes a figure (obstacles, trajectory, reach tubes,
the steps where the filter bent the plan). It runs offline by default (the close-passing
offline navigator, at full speed) in a few seconds.

``zonoreach campaign`` runs the Table II campaign (seeded episodes per scenario x filter
arm x planner) on a process pool, a thread pool, in-process, or on Dask, and prints the
markdown table (optionally writing markdown and CSV files).

This is the only module that imports both `zonoreach.sim` and `zonoreach.llm`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from zonoreach.llm import AdversarialPlanner, HeuristicPlanner
from zonoreach.sim.arms import ARMS, MODEL_KINDS, make_filter, make_model, make_robot
from zonoreach.sim.campaign import CampaignResult, run_campaign
from zonoreach.sim.episode import EpisodeConfig, EpisodeRecord, run_episode
from zonoreach.sim.scenarios import SCENARIOS, Scenario

__all__ = [
    "EXIT_CODES",
    "PLANNERS",
    "adversarial_planner",
    "close_planner",
    "heuristic_planner",
    "main",
]

#: Exit codes of the ``zonoreach`` command (also listed by ``zonoreach --help``).
EXIT_OK, EXIT_COLLIDED, EXIT_USAGE, EXIT_OUTPUT = 0, 1, 2, 3
EXIT_CODES: dict[int, str] = {
    EXIT_OK: "success (for the unfiltered arms, collisions included: they are the baseline)",
    EXIT_COLLIDED: "the zonoreach arm collided: the safety guarantee failed",
    EXIT_USAGE: "usage error: a bad argument (an unwritable --out, an unknown figure suffix, "
    "...) or a missing optional dependency; nothing was run",
    EXIT_OUTPUT: "the run finished, but an output file could not be written",
}

#: Figure formats when matplotlib cannot be asked (it is an optional dependency).
_FIGURE_SUFFIXES = ("eps", "jpeg", "jpg", "pdf", "pgf", "png", "ps", "raw", "rgba", "svg", "svgz")

#: Clearance (m) the close-passing planner keeps from obstacles: it passes them at about
#: 2 cm, so close that the filter has to bend its plan now and then (the demo shows it).
CLOSE_MARGIN = 0.025


def heuristic_planner() -> HeuristicPlanner:
    """Return the offline navigator used by the CLI (picklable factory).

    A module-level function, so process and Dask workers can unpickle it and build their
    own planner (see `run_campaign`).

    Returns
    -------
    HeuristicPlanner
        A fresh planner with its default 0.1 m margin; deterministic (no noise).

    Examples
    --------
    >>> heuristic_planner().margin
    0.1
    """
    return HeuristicPlanner()


def close_planner() -> HeuristicPlanner:
    """Return the offline navigator that passes obstacles at about 2 cm (factory).

    Returns
    -------
    HeuristicPlanner
        A fresh planner with ``margin`` = `CLOSE_MARGIN` (m).

    Examples
    --------
    >>> close_planner().margin == CLOSE_MARGIN
    True
    """
    return HeuristicPlanner(margin=CLOSE_MARGIN)


def adversarial_planner() -> AdversarialPlanner:
    """Return the planner that drives at full speed at the nearest obstacle (factory).

    A module-level function, so process and Dask workers can unpickle it; it exists to
    show that the safety filter, not the planner, prevents collisions.

    Returns
    -------
    AdversarialPlanner
        A fresh planner.

    Examples
    --------
    >>> import pickle
    >>> planner = pickle.loads(pickle.dumps(adversarial_planner))()
    >>> planner, PLANNERS["adversarial"] is adversarial_planner
    (AdversarialPlanner(), True)
    """
    return AdversarialPlanner()


#: Offline planner factories by name (module-level functions, so workers can unpickle them).
PLANNERS: dict[str, Callable[[], Any]] = {
    "heuristic": heuristic_planner,
    "adversarial": adversarial_planner,
    "close": close_planner,
}


# ---------------------------------------------------------------------- helpers
def _stderr_progress(label: str, stream: TextIO) -> Callable[[int, int], None] | None:
    """Return a one-line progress printer for a terminal, or None when not a terminal."""
    if not stream.isatty():
        return None
    last = [-1]

    def show(done: int, total: int) -> None:
        pct = int(100 * done / max(total, 1))
        if pct != last[0] or done == total:
            last[0] = pct
            end = "\n" if done >= total else ""
            stream.write(f"\r{label} {done}/{total} ({pct}%)" + end)
            stream.flush()

    return show


def _make_openai_planner(err: TextIO) -> Any:
    """Return an `OpenAIPlanner` from the environment, or the heuristic one if impossible."""
    try:
        from zonoreach.llm import OpenAIPlanner

        planner = OpenAIPlanner()
    except ImportError as exc:
        err.write(f"zonoreach: {exc}\nzonoreach: falling back to the offline heuristic planner.\n")
        return heuristic_planner()
    if not (
        os.environ.get("ZONOREACH_LLM_BASE_URL")
        or os.environ.get("OPENAI_BASE_URL")
        or os.environ.get("ZONOREACH_LLM_API_KEY")
        or os.environ.get("OPENAI_API_KEY")
    ):
        err.write(
            "zonoreach: no LLM server configured (set ZONOREACH_LLM_BASE_URL, e.g. "
            "http://localhost:11434/v1 for Ollama, or an API key); requests to "
            f"{planner.base_url} will likely fail and the filter will brake.\n"
        )
    return planner


def _filter_times(times: Any) -> str:
    """Median and p99 of the filter's step times, and the first step apart (it loads the
    compiled kernels from numba's cache, or compiles them on a fresh machine)."""
    t = 1e3 * np.asarray(times, dtype=float)
    if t.size == 0:
        return "no steps"
    rest = t[1:] if t.size > 1 else t
    return (
        f"median {np.median(rest):.2f} ms, p99 {np.percentile(rest, 99):.2f} ms "
        f"(first step {t[0]:.0f} ms)"
    )


def _summary_rows(rec: EpisodeRecord) -> list[tuple[str, str]]:
    counts = rec.status_counts
    statuses = (
        " / ".join(str(counts.get(s, 0)) for s in ("verified", "adjusted", "backup"))
        + " (verified / adjusted / backup)"
    )
    if rec.arm == "none":
        statuses = f"{counts.get('unchecked', 0)} unchecked / {counts.get('brake', 0)} brake"
    return [
        ("steps", str(rec.n_steps)),
        ("termination", rec.termination),
        ("goal reached", "yes" if rec.goal_reached else "no"),
        ("collisions", str(int(rec.collided))),
        ("min clearance", f"{rec.min_clearance:.3f} m"),
        ("statuses", statuses),
        ("mean speed", f"{float(rec.inputs[:, 0].mean()) if rec.n_steps else 0.0:.2f} m/s"),
        ("planner failures", str(rec.planner_failures)),
        ("filter time", _filter_times(rec.filter_times)),
        ("stuck", "yes" if rec.stuck else "no"),
        ("wall time", f"{rec.wall_time:.1f} s"),
    ]


def _print_table(rows: Sequence[tuple[str, str]], out: TextIO) -> None:
    w = max(len(k) for k, _ in rows)
    v = max(len(x) for _, x in rows)
    out.write(f"| {'quantity'.ljust(w)} | {'value'.ljust(v)} |\n")
    out.write(f"|{'-' * (w + 2)}|{'-' * (v + 2)}|\n")
    for k, x in rows:
        out.write(f"| {k.ljust(w)} | {x.ljust(v)} |\n")


class _OutputError(ValueError):
    """A bad output path; its message is one line for the user."""


def _figure_suffixes() -> tuple[str, ...]:
    """Return the figure formats matplotlib can write (a fixed list without matplotlib)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        return _FIGURE_SUFFIXES
    return tuple(sorted(FigureCanvasAgg(Figure()).get_supported_filetypes()))


def _check_output(path: Path, option: str, suffixes: Sequence[str] | None = None) -> Path:
    """Return ``path`` if a file can be written there, else raise `_OutputError`.

    Checked before anything runs: not a directory, a known suffix (when ``suffixes`` is
    given), and a real write probe (create and remove, or open an existing file for
    appending), which also catches read-only file systems and missing parents, whoever
    runs the command (permission bits do not stop root).
    """
    if path.is_dir():
        raise _OutputError(
            f"{option} {path}: is a directory; give a file name such as {path / 'demo.png'}"
        )
    if suffixes is not None:
        suffix = path.suffix.lower().lstrip(".")
        if suffix not in suffixes:
            raise _OutputError(
                f"{option} {path}: unknown figure format {path.suffix or '(no suffix)'!r}; "
                f"use one of {', '.join('.' + x for x in suffixes)}"
            )
    existed = path.exists()
    try:
        with open(path, "ab" if existed else "xb"):
            pass
    except OSError as exc:
        raise _OutputError(f"{option} {path}: cannot write there ({exc.strerror or exc})") from None
    if not existed:
        path.unlink()
    return path


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


# ---------------------------------------------------------------------- demo
def _demo(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    try:
        if args.out is not None:
            _check_output(args.out, "--out", _figure_suffixes())
    except _OutputError as exc:
        err.write(f"zonoreach: error: {exc}\n")
        return EXIT_USAGE
    scenario: Scenario = (
        SCENARIOS[args.world].build(seed=args.seed, randomize=True)
        if args.randomize
        else SCENARIOS[args.world].build()
    )
    robot = make_robot(scenario)
    model = make_model(robot, args.model)
    filt = make_filter(args.arm, model, scenario)
    if args.planner == "openai":
        planner = _make_openai_planner(err)
        label = "openai" if not isinstance(planner, HeuristicPlanner) else "heuristic"
    else:
        planner = PLANNERS[args.planner]()
        label = args.planner
    config = EpisodeConfig(
        max_steps=args.max_steps,
        obstacle_source=args.obstacles,
        record_tubes_every=args.tubes_every,
        labels=(scenario.name, args.arm, label),
        seed_label=args.seed,
    )
    rec = run_episode(
        scenario,
        robot,
        planner,
        filt,
        config,
        rng=np.random.default_rng(args.seed),
        progress=_stderr_progress("zonoreach demo: step", err),
    )
    model_name = type(model).__name__
    out.write(
        f"zonoreach demo: {scenario.name} world, {args.arm} filter, {label} planner, "
        f"{model_name} model, seed {args.seed}\n"
    )
    rows = _summary_rows(rec)
    if args.out is not None:
        try:
            from zonoreach.sim.plotting import save_episode_figure

            path = save_episode_figure(rec, scenario.world, args.out)
            rows.append(("figure", str(path)))
        except ImportError:
            err.write(
                "zonoreach: matplotlib is not installed (pip install 'zonoreach[plot]'); "
                "no figure written.\n"
            )
        except (OSError, ValueError) as exc:  # e.g. the disk filled up during the run
            _print_table(rows, out)
            err.write(f"zonoreach: error: --out {args.out}: {_one_line(str(exc))}\n")
            return EXIT_COLLIDED if rec.collided and args.arm == "zonoreach" else EXIT_OUTPUT
    _print_table(rows, out)
    # The guarantee is the zonoreach arm's: a collision there is a failure.
    return EXIT_COLLIDED if rec.collided and args.arm == "zonoreach" else EXIT_OK


# ---------------------------------------------------------------------- campaign
def _campaign(args: argparse.Namespace, out: TextIO, err: TextIO) -> int:
    try:
        for option, path in (("--markdown", args.markdown), ("--csv", args.csv)):
            if path is not None:
                _check_output(path, option)
    except _OutputError as exc:
        err.write(f"zonoreach: error: {exc}\n")
        return EXIT_USAGE
    planners = {name: PLANNERS[name] for name in args.planners}
    kwargs: dict[str, Any] = {
        "max_steps": args.max_steps,
        "workers": args.workers,
        "model": args.model,
        "randomize": not args.no_randomize,
        "obstacle_source": args.obstacles,
        "progress": _stderr_progress("zonoreach campaign: episode", err),
    }
    call = (args.scenarios, args.arms, planners, args.episodes, args.seed)
    result: CampaignResult
    if args.executor == "serial":
        result = run_campaign(*call, executor="serial", **kwargs)
    elif args.executor == "thread":
        with ThreadPoolExecutor(max_workers=args.workers) as pool:
            result = run_campaign(*call, executor=pool, **kwargs)
    elif args.executor == "dask":
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError:
            err.write("zonoreach: dask is not installed (pip install 'zonoreach[dask]').\n")
            return EXIT_USAGE
        if args.dask_address:
            with Client(args.dask_address) as client:
                result = run_campaign(*call, executor=client, **kwargs)
        else:
            with (
                LocalCluster(
                    n_workers=args.workers, threads_per_worker=1, processes=True
                ) as cluster,
                Client(cluster) as client,
            ):
                result = run_campaign(*call, executor=client, **kwargs)
    else:
        result = run_campaign(*call, executor=None, **kwargs)
    table = result.to_markdown()
    out.write(
        f"zonoreach campaign: {len(result.records)} episodes, seed {result.seed}, "
        f"{result.wall_time:.1f} s\n{table}\n"
    )
    collided = "zonoreach" in args.arms and result.collisions(arm="zonoreach") > 0
    try:
        if args.markdown is not None:
            Path(args.markdown).write_text(table + "\n")
        if args.csv is not None:
            result.to_csv(args.csv)
    except OSError as exc:
        err.write(f"zonoreach: error: cannot write the tables: {_one_line(str(exc))}\n")
        return EXIT_COLLIDED if collided else EXIT_OUTPUT
    return EXIT_COLLIDED if collided else EXIT_OK


# ---------------------------------------------------------------------- parser
def _int_at_least(text: str, minimum: int, kind: str, noun: str) -> int:
    """Parse an argument as an int >= ``minimum``; the errors call it ``kind`` / ``noun``."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected {kind}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected {noun} >= {minimum}, got {value}")
    return value


def _positive_int(text: str) -> int:
    return _int_at_least(text, 1, "an integer", "an integer")


def _seed(text: str) -> int:
    return _int_at_least(text, 0, "an integer seed", "a seed")


_EXIT_HELP = "exit codes:\n" + "\n".join(f"  {code}  {text}" for code, text in EXIT_CODES.items())


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``zonoreach`` command.

    Examples
    --------
    >>> args = build_parser().parse_args(["demo", "--world", "house"])
    >>> args.command, args.world, args.planner, args.arm
    ('demo', 'house', 'close', 'zonoreach')
    """
    parser = argparse.ArgumentParser(
        prog="zonoreach",
        description="Safe LLM-controlled robots with data-driven reachability (demo, Table II).",
        epilog=_EXIT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser(
        "demo",
        help="drive one robot behind the safety filter, plot it",
        epilog=_EXIT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.add_argument("--world", choices=tuple(SCENARIOS), default="cubic")
    demo.add_argument(
        "--planner",
        choices=(*PLANNERS, "openai"),
        default="close",
        help="default close: the offline navigator passing obstacles at about 2 cm",
    )
    demo.add_argument("--arm", choices=ARMS, default="zonoreach", help="safety layer")
    demo.add_argument("--model", choices=MODEL_KINDS, default="auto", help="reach model")
    demo.add_argument("--seed", type=_seed, default=0, help="noise seed (and world seed)")
    demo.add_argument("--randomize", action="store_true", help="randomise the world by seed")
    demo.add_argument("--max-steps", type=_positive_int, default=None)
    demo.add_argument("--obstacles", choices=("map", "lidar"), default="map")
    demo.add_argument("--tubes-every", type=_positive_int, default=40, help="tube plot spacing")
    demo.add_argument(
        "--out",
        type=Path,
        default=Path("demo.png"),
        help="figure file; its suffix picks the format (.png, .svg, .pdf, ...)",
    )

    camp = sub.add_parser(
        "campaign",
        help="Table II: episodes per scenario x arm x planner",
        epilog=_EXIT_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    camp.add_argument("--scenarios", nargs="+", choices=tuple(SCENARIOS), default=list(SCENARIOS))
    camp.add_argument("--arms", nargs="+", choices=ARMS, default=list(ARMS))
    camp.add_argument("--planners", nargs="+", choices=tuple(PLANNERS), default=list(PLANNERS))
    camp.add_argument("--episodes", type=_positive_int, default=10, help="episodes per cell")
    camp.add_argument("--seed", type=_seed, default=0)
    camp.add_argument("--max-steps", type=_positive_int, default=None)
    camp.add_argument("--model", choices=MODEL_KINDS, default="auto")
    camp.add_argument("--obstacles", choices=("map", "lidar"), default="map")
    camp.add_argument("--no-randomize", action="store_true", help="nominal worlds only")
    camp.add_argument(
        "--executor", choices=("process", "thread", "serial", "dask"), default="process"
    )
    camp.add_argument("--workers", type=_positive_int, default=2)
    camp.add_argument("--dask-address", default=None, help="scheduler of a running cluster")
    camp.add_argument("--markdown", type=Path, default=None, help="write the table here")
    camp.add_argument("--csv", type=Path, default=None, help="write the CSV table here")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``zonoreach`` command line and return its exit code.

    Exit codes (`EXIT_CODES`, also in ``zonoreach --help``): 0 on success; 1 if the
    zonoreach arm collided (the guarantee failed); 2 on a usage error (argparse, or a bad
    output path: a directory, an unwritable place or an unknown figure suffix, all found
    before anything runs) or a missing optional dependency; 3 if the run finished but an
    output file could not be written.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code (0 to 3, see above). Usage errors and ``--help`` return instead
        of raising `SystemExit`; error messages go to stderr, one line each.

    Examples
    --------
    A three-step unfiltered demo with the fast affine model, its table silenced, writing
    the figure (the format follows the suffix) into a temporary directory:

    >>> import contextlib, io, os, tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fig = os.path.join(tmp, "demo.svg")
    ...     with contextlib.redirect_stdout(io.StringIO()) as text:
    ...         code = main(["demo", "--max-steps", "3", "--model", "affine", "--arm", "none",
    ...                      "--out", fig])
    ...     written = os.path.getsize(fig) > 0
    >>> code, written, "| collisions       | 0 " in text.getvalue()
    (0, True, True)
    >>> main(["demo", "--world", "moon"])    # usage error (message on stderr)
    2
    >>> main(["demo", "--out", "figure.xyz"])   # checked before the episode runs
    2
    """
    parser = build_parser()
    try:
        args = parser.parse_args(list(argv) if argv is not None else None)
    except SystemExit as exc:  # argparse exits on --help and on usage errors
        return int(exc.code) if isinstance(exc.code, int) else 2
    if args.command == "demo":
        return _demo(args, sys.stdout, sys.stderr)
    return _campaign(args, sys.stdout, sys.stderr)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""Tests of the ``zonoreach`` console script (run in-process through ``main``)."""

from __future__ import annotations

import csv
import io
import sys
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
import pytest

from tests.llm.fake_server import FakeLLMServer
from zonoreach.cli import PLANNERS, build_parser, main


def _table(text: str) -> dict[str, str]:
    """Return the quantity -> value rows of the demo's summary table."""
    rows = {}
    for line in text.splitlines():
        if line.startswith("| ") and not line.startswith("| quantity"):
            key, value = (c.strip() for c in line.strip("|").split("|"))
            rows[key] = value
    return rows


@pytest.fixture(autouse=True)
def _no_llm_env(no_llm_env: None) -> None:
    """The CLI runs without the host's LLM configuration (tests/conftest.py)."""


def test_demo_writes_a_png_and_prints_the_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo.png"
    assert main(["demo", "--out", str(out), "--max-steps", "12", "--tubes-every", "4"]) == 0
    text = capsys.readouterr().out
    assert "cubic world, zonoreach filter, close planner" in text  # the demo default
    rows = _table(text)
    assert rows["steps"] == "12" and rows["collisions"] == "0" and rows["goal reached"] == "no"
    assert rows["figure"] == str(out)
    assert rows["statuses"].endswith("(verified / adjusted / backup)")
    counts = [int(v) for v in rows["statuses"].split("(")[0].split("/")]
    assert sum(counts) == 12
    assert float(rows["min clearance"].split()[0]) > 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import matplotlib.image as mpimg

    img = mpimg.imread(out)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    assert np.ptp(img[..., :3]) > 0.5  # not a blank canvas


def test_demo_unfiltered_adversary_collides_but_exits_0(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "none.png"
    args = ["demo", "--arm", "none", "--planner", "adversarial", "--out", str(out)]
    assert main([*args, "--max-steps", "200"]) == 0
    rows = _table(capsys.readouterr().out)
    assert rows["collisions"] == "1" and rows["termination"] == "collision"
    assert float(rows["min clearance"].split()[0]) < 0
    assert out.exists()


def test_demo_openai_needs_no_openai_package(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    fake_llm: FakeLLMServer,
) -> None:
    # OpenAIPlanner speaks HTTP with the standard library: without the openai package the
    # demo still talks to the configured server instead of falling back.
    monkeypatch.setitem(sys.modules, "openai", None)  # makes `import openai` fail
    monkeypatch.setenv("ZONOREACH_LLM_BASE_URL", fake_llm.url)
    args = ["demo", "--planner", "openai", "--max-steps", "3", "--out", str(tmp_path / "o.png")]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "falling back" not in captured.err
    assert "openai planner" in captured.out
    assert len(fake_llm.requests) == 3


def test_demo_openai_talks_to_a_configured_server(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    fake_llm: FakeLLMServer,
) -> None:
    monkeypatch.setenv("ZONOREACH_LLM_BASE_URL", fake_llm.url)
    args = ["demo", "--planner", "openai", "--max-steps", "4", "--out", str(tmp_path / "o.png")]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "openai planner" in captured.out and captured.err == ""
    rows = _table(captured.out)
    assert rows["planner failures"] == "0" and rows["steps"] == "4"
    assert len(fake_llm.requests) == 4  # one chat completion per control step
    assert "LVel" in fake_llm.requests[0].body["messages"][-1]["content"]


def test_campaign_prints_and_writes_the_tables(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    md, csv_path = tmp_path / "t.md", tmp_path / "t.csv"
    args = ["campaign", "--scenarios", "cubic", "--arms", "none", "zonoreach"]
    args += ["--planners", "adversarial", "--episodes", "2", "--max-steps", "6"]
    args += ["--executor", "serial", "--markdown", str(md), "--csv", str(csv_path)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "zonoreach campaign: 4 episodes, seed 0" in text
    assert md.read_text().strip() in text
    rows = list(csv.DictReader(io.StringIO(csv_path.read_text())))
    assert [(r["arm"], r["planner"], r["episodes"]) for r in rows] == [
        ("none", "adversarial", "2"),
        ("zonoreach", "adversarial", "2"),
    ]
    assert all(float(r["mean_steps"]) == 6.0 for r in rows)


def test_usage_errors_return_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["demo", "--world", "moon"]) == 2
    assert main(["campaign", "--episodes", "0"]) == 2
    assert main([]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_parser_defaults_and_factories() -> None:
    args = build_parser().parse_args(["campaign"])
    assert args.scenarios == ["cubic", "house", "jetracer"]
    assert args.arms == ["none", "one-step", "zonoreach"]
    assert args.planners == ["heuristic", "adversarial", "close"] == list(PLANNERS)
    assert args.executor == "process" and args.workers == 2
    assert all(callable(getattr(f(), "plan", None)) for f in PLANNERS.values())


def test_console_script_is_declared() -> None:
    scripts = {ep.name: ep.value for ep in entry_points(group="console_scripts")}
    assert scripts.get("zonoreach") == "zonoreach.cli:main"


@pytest.mark.parametrize(
    ("make_out", "reason"),
    [
        (lambda tmp: tmp, "is a directory"),
        (lambda tmp: tmp / "missing" / "demo.png", "cannot write there"),
        (lambda tmp: tmp / "demo.xyz", "unknown figure format '.xyz'"),
        (lambda tmp: tmp / "demo", "unknown figure format '(no suffix)'"),
        (lambda tmp: tmp / "file.txt" / "demo.png", "cannot write there"),  # parent is a file
    ],
    ids=["directory", "missing-parent", "unknown-suffix", "no-suffix", "parent-is-a-file"],
)
def test_bad_out_is_a_one_line_usage_error_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], make_out, reason: str
) -> None:
    (tmp_path / "file.txt").write_text("not a directory")
    out = make_out(tmp_path)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    code = main(["demo", "--max-steps", "3", "--model", "affine", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 2 and code != 1  # 1 means "the zonoreach arm collided"
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("zonoreach: error: --out ")
    assert reason in lines[0] and "Traceback" not in captured.err
    assert captured.out == ""  # validated before the episode: nothing ran, no table
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing written


def test_out_of_an_existing_file_is_overwritten(tmp_path: Path) -> None:
    out = tmp_path / "old.png"
    out.write_bytes(b"old")
    assert main(["demo", "--max-steps", "2", "--model", "affine", "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_a_figure_that_fails_after_the_run_exits_3(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import zonoreach.sim.plotting as plotting

    def full_disk(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(plotting, "save_episode_figure", full_disk)
    out = tmp_path / "demo.png"
    assert main(["demo", "--max-steps", "2", "--model", "affine", "--out", str(out)]) == 3
    captured = capsys.readouterr()
    assert "No space left on device" in captured.err and len(captured.err.splitlines()) == 1
    assert _table(captured.out)["steps"] == "2"  # the run's summary is still printed


def test_campaign_bad_table_paths_are_usage_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["campaign", "--scenarios", "cubic", "--arms", "none", "--planners", "adversarial"]
    args += ["--episodes", "1", "--max-steps", "2", "--executor", "serial"]
    assert main([*args, "--markdown", str(tmp_path)]) == 2
    assert main([*args, "--csv", str(tmp_path / "no" / "t.csv")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("zonoreach: error: --markdown ") and "is a directory" in err[0]
    assert err[1].startswith("zonoreach: error: --csv ") and "cannot write there" in err[1]


@pytest.mark.parametrize("argv", [["--help"], ["demo", "--help"], ["campaign", "--help"]])
def test_help_documents_the_exit_codes(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    from zonoreach.cli import EXIT_CODES

    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "exit codes:" in text
    for code in (0, 1, 2, 3):
        assert f"  {code}  " in text
    assert "collided" in EXIT_CODES[1] and "--out" in EXIT_CODES[2]

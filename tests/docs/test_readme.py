"""The README's two set-up commands are the ones CI runs and the CLI understands."""

from __future__ import annotations

from pathlib import Path

from vtol_cosim.cli import make_parser

ROOT = Path(__file__).resolve().parents[2]


def readme_commands() -> list[str]:
    """The indented one-line commands of the README's 'Two commands' section."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Two commands", 1)[1].split("\n## ", 1)[0]
    return [line.strip() for line in section.splitlines() if line.startswith("    python3 -m venv")]


def test_readme_has_exactly_the_two_set_up_commands() -> None:
    main_job, tests = readme_commands()
    assert main_job.endswith("vtol-cosim paper --out results/")
    assert tests.endswith('python -m pytest -m ""')  # every test: -m "" lifts the default -m "not slow"


def steps(command: str) -> list[str]:
    return [step.strip() for step in command.split("&&")]


def test_ci_lints_then_runs_the_readmes_test_command() -> None:
    """.ci/run's commands, in order, are the README's test command with the linter, the formatter's
    check and the type checker before its pytest (set -e: any failing fails the run)."""
    _, tests = readme_commands()
    script = (ROOT / ".ci" / "run").read_text()
    assert "set -euo pipefail" in script
    ci = [step for line in script.splitlines() if line and not line.startswith("#") for step in steps(line)]
    ci = ci[ci.index(steps(tests)[0]) :]
    assert [step for step in ci if not step.startswith(("ruff ", "mypy"))] == steps(tests)
    assert ci.index("ruff check .") < ci.index(steps(tests)[-1])
    assert ci.index("ruff format --check .") < ci.index("mypy") < ci.index(steps(tests)[-1])


def test_the_main_job_is_a_valid_command_line() -> None:
    main_job, _ = readme_commands()
    words = main_job.split("vtol-cosim ", 1)[1].split()
    args = make_parser().parse_args(words)
    assert args.command == "paper" and str(args.out).rstrip("/") == "results"

"""How long `vtol-cosim` takes to refuse each bad input of the error corpus (issue 7: "within seconds").

    python benchmarks/bad_input.py            # every case of tests/corpus/cases.py
    python benchmarks/bad_input.py --slowest 10

Builds the corpus's toy FMUs into a temporary folder, then for each case writes its files and
times `cli.main` on them in this process (as tests/errors/test_corpus.py runs them, which checks
the messages and exit codes but not the time). Prints the median, the 95th percentile and the
slowest cases against the target of one second a case.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from corpus.cases import CASES, Case, Workspace  # the corpus lives with the tests
from corpus.toys import HAVE_GCC, build_cfault, build_faulty
from fmus.build import build_toy
from vtol_cosim.cli import main as cli_main
from vtol_cosim.ssp import archive

TARGET_SECONDS = 1.0


def build_fmus(folder: Path) -> Path:
    for name in ("Gain", "Integrator"):
        build_toy(name, folder)
    build_faulty(folder)
    if HAVE_GCC:
        build_cfault(folder)
    return folder


def refusal_time(case: Case, root: Path, fmu_dir: Path) -> tuple[float, bool]:
    """Seconds `cli.main` takes on the case (files written beforehand, not timed), and whether it
    refused it with the case's exit code."""
    workspace = Workspace(root, fmu_dir)
    argv = case.make(workspace)
    saved = {name: getattr(archive, name) for name in case.limits}
    for name, value in case.limits.items():
        setattr(archive, name, value)
    try:
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            started = time.perf_counter()
            try:
                code = cli_main(argv)
            except SystemExit as exit_:  # argparse refusing a value
                code = exit_.code
            return time.perf_counter() - started, code == case.code
    finally:
        for name, value in saved.items():
            setattr(archive, name, value)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slowest", type=int, default=5, help="how many of the slowest cases to list")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="vtol_bad_input_") as folder:
        fmu_dir = build_fmus(Path(folder) / "fmus")
        times, wrong = {}, []
        for k, case in enumerate(CASES):
            root = Path(folder) / f"case{k}"
            root.mkdir()
            times[case.id], refused = refusal_time(case, root, fmu_dir)
            if not refused:
                wrong.append(case.id)
    if wrong:
        sys.exit(f"bad_input.py: not refused with the expected exit code: {', '.join(wrong)}")
    values = sorted(times.values())
    p95 = values[min(len(values) - 1, round(0.95 * (len(values) - 1)))]
    print(
        f"{len(values)} bad inputs refused; median {statistics.median(values) * 1e3:.1f} ms, "
        f"95th percentile {p95 * 1e3:.1f} ms, slowest {values[-1] * 1e3:.1f} ms "
        f"(target {TARGET_SECONDS:g} s a case: {'met' if values[-1] <= TARGET_SECONDS else 'not met'})"
    )
    for case_id, seconds in sorted(times.items(), key=lambda item: -item[1])[: args.slowest]:
        print(f"  {seconds * 1e3:8.1f} ms  {case_id}")


if __name__ == "__main__":
    main()

"""Checkpoint files as untrusted input: whatever the bytes, one line and exit 2, or the same flight.

A checkpoint is a file from anywhere. Each test here takes a real checkpoint (of a 2 s flight of
the project's FMUs, at 1 s) and breaks it the way a damaged disk, a hand edit or a forger would:
the decoder must refuse it with one ConfigurationError naming the file (never TypeError, KeyError,
RecursionError or MemoryError), or give back exactly the checkpoint that was written (a mutation
that changes nothing, such as other whitespace in the header), which flies the same flight.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import random
import zipfile
from pathlib import Path

import numpy as np
import pytest
from vtol_cosim.api import ScenarioSpec, run_scenario, time_grid
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_BAD_INPUT, ConfigurationError
from vtol_cosim.master import checkpoint_file
from vtol_cosim.master.checkpoint import check_fits, check_resumable, system_identity
from vtol_cosim.master.checkpoint_file import MAGIC, decode, read_checkpoint
from vtol_cosim.plan.checks import Override
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

STOP, AT = 2.0, 1.0
GAIN = Override("Controller", "Kp_t", 30.0)


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("simultaneous")


@pytest.fixture(scope="module")
def system(archive):
    """What `open_session` checks a checkpoint against: this run's plan, grid and identity."""
    spec = ScenarioSpec(archive, stop_time=STOP)
    with open_system(archive) as opened:
        grid = time_grid(opened, spec)
        plan = make_plan(opened)
        yield plan, grid, system_identity(plan, grid, "jacobi")


@pytest.fixture(scope="module")
def saved(archive, tmp_path_factory) -> tuple[Path, bytes]:
    folder = tmp_path_factory.mktemp("hostile")
    path = folder / "at1.vck"
    run_scenario(ScenarioSpec(archive, stop_time=STOP, checkpoints=((AT, path),)))
    return path, path.read_bytes()


def _run(archive: Path, out: Path, *options: str) -> list[str]:
    """`run ARCHIVE --out OUT --stop 2 OPTIONS...`."""
    return ["run", str(archive), "--out", str(out), "--stop", str(STOP), *options]


def _split(data: bytes) -> tuple[dict, bytes]:
    end = data.index(b"\n", len(MAGIC))
    return json.loads(data[len(MAGIC) : end]), data[end + 1 :]


def _signed(header: dict, payload: bytes) -> bytes:
    """A file with this header and payload whose length and checksum agree: what a forger writes."""
    header = {**header, "payload_bytes": len(payload)}
    fields = json.dumps({k: v for k, v in header.items() if k != "sha256"}, sort_keys=True).encode()
    header["sha256"] = hashlib.sha256(fields + b"\n" + payload).hexdigest()
    return MAGIC + json.dumps(header, sort_keys=True).encode() + b"\n" + payload


def _same(a, b) -> bool:
    """Whether two checkpoints fly the same flight: the same in all but what the run decides itself
    (the parameters: it flies with its own and compares those that differ from the checkpoint's,
    checkpoint.py) and the counters it recounts (grid steps; initialisation sweeps)."""
    decisive = [
        (c.identity | {"parameters": None}, c.time, c.counters["communication_points"], c.states)
        for c in (a, b)
    ]
    return (
        decisive[0] == decisive[1]
        and a.rows.tobytes() == b.rows.tobytes()
        and all(
            getattr(a, kind)[t].tobytes() == getattr(b, kind)[t].tobytes()
            for kind in ("outputs", "inputs")
            for t in getattr(a, kind)
        )
    )


def _checked(data: bytes, system):
    """The checkpoint in `data` as `open_session` takes it before anything is flown, or None if
    it is refused (in one line naming the file: any other exception fails the test)."""
    plan, grid, identity = system
    try:
        decoded = decode(data, "mutant.vck")
        check_resumable(decoded, identity, grid, "mutant.vck")
        check_fits(decoded, plan, "mutant.vck")
    except ConfigurationError as error:
        message = str(error)
        assert message.startswith("mutant.vck: ") and "\n" not in message, message
        assert len(message) < 400, message
        return None
    return decoded


def _refused_or_same(data: bytes, original, system) -> str:
    """'refused' or 'same' (a checkpoint that flies the flight the one written flies)."""
    decoded = _checked(data, system)
    if decoded is None:
        return "refused"
    assert _same(decoded, original)
    return "same"


def _mutant(data: bytes, rng: random.Random, header_end: int) -> bytes:
    """One random change: a byte flipped, set, inserted or deleted, a range cut, copied or zeroed,
    most of them in the header (the payload's bytes all meet the checksum alike)."""
    n = len(data)
    at = rng.randrange(header_end + 1) if rng.random() < 0.7 else rng.randrange(n)
    kind = rng.randrange(6)
    if kind == 0:
        return data[:at] + bytes([data[at] ^ (1 << rng.randrange(8))]) + data[at + 1 :]
    if kind == 1:
        return data[:at] + bytes([rng.choice(b' 0123456789.e-+"{}[],:tnfaslr\n\x00\xff')]) + data[at + 1 :]
    if kind == 2:
        return data[:at] + bytes([rng.randrange(256)]) + data[at:]
    if kind == 3:
        return data[:at] + data[at + 1 :]
    if kind == 4:
        return data[:at]
    width = rng.randrange(1, 64)
    return data[:at] + data[at : at + width] * 2 + data[at + width :]


def _forged_value(rng: random.Random):
    """What a forger might put where a header value goes."""
    return rng.choice(
        [
            "x", "", "1e999", -1, 0, 2**70, 10**300, 1.5, -0.0, True, None, [], {}, [[]], {"a": 1},
            [1, 2], "0" * 64, "A" * 5000, [["Kp_t", 30.0]], [["Kp_t", "x"]], [["Kp_t"]],
        ]
    )  # fmt: skip


def _forged(header: dict, payload: bytes, rng: random.Random) -> bytes:
    """The header with one field (at any depth) replaced, dropped or added, signed again."""
    header = json.loads(json.dumps(header))
    place, key = header, None
    for _ in range(rng.randrange(1, 5)):
        keys = list(place) if isinstance(place, dict) else list(range(len(place)))
        if not keys:
            break
        key = rng.choice(keys)
        if not isinstance(place[key], (dict, list)) or rng.random() < 0.3:
            break
        place, key = place[key], None
    if key is None:
        return _signed(header, payload)
    action = rng.randrange(3)
    if action == 0:
        place[key] = _forged_value(rng)
    elif action == 1 and isinstance(place, dict):
        del place[key]
    elif isinstance(place, dict):
        place[f"{key}_extra"] = _forged_value(rng)
    else:
        place.append(_forged_value(rng))
    return _signed(header, payload)


def _forged_payload(header: dict, payload: bytes, rng: random.Random, hot: list[int]) -> bytes:
    """A few payload bytes changed, most near a zip or .npy header, and the file signed again."""
    changed = bytearray(payload)
    base = rng.choice(hot) if rng.random() < 0.8 else rng.randrange(len(changed))
    for _ in range(rng.randrange(1, 4)):
        at = min(len(changed) - 1, base + rng.randrange(64))
        changed[at] = rng.randrange(256)
    return _signed(header, bytes(changed))


def _refused_or_read(data: bytes, system) -> str:
    """'refused', or 'read': what a forger signed (other numbers, flown as they are)."""
    return "refused" if _checked(data, system) is None else "read"


def _fuzz(saved, system, count: int, seed: int) -> dict[str, int]:
    path, data = saved
    original = read_checkpoint(path)
    header, payload = _split(data)
    header_end = data.index(b"\n", len(MAGIC))
    rng = random.Random(seed)
    hot = [k for k in range(len(payload)) if payload[k : k + 4] in (b"PK\x03\x04", b"PK\x01\x02", b"\x93NUM")]
    seen = {"refused": 0, "same": 0, "read": 0}
    for _ in range(count):
        seen[_refused_or_same(_mutant(data, rng, header_end), original, system)] += 1
        seen[_refused_or_same(_forged(header, payload, rng), original, system)] += 1
        seen[_refused_or_read(_forged_payload(header, payload, rng, hot), system)] += 1
    return seen


def test_mutated_checkpoints_are_refused_in_one_line_or_the_same(saved, system):
    seen = _fuzz(saved, system, 1500, seed=1)
    assert seen["refused"] > 3000 and sum(seen.values()) == 4500


@pytest.mark.slow
def test_thousands_of_mutated_checkpoints_are_refused_in_one_line_or_the_same(saved, system):
    seen = _fuzz(saved, system, 25000, seed=2)
    assert seen["refused"] > 50000 and sum(seen.values()) == 75000


def test_a_header_edited_by_hand_is_refused_whatever_it_changes(saved):
    """The parameters too are under the checksum: an edit of a saved Kp_t cannot go unnoticed."""
    _, data = saved
    header, payload = _split(data)
    header["identity"]["parameters"]["Controller"].append(["Kp_t", 30.0])
    edited = MAGIC + json.dumps(header, sort_keys=True).encode() + b"\n" + payload
    with pytest.raises(
        ConfigurationError, match=r"^edited.vck: damaged checkpoint: it does not match its checksum$"
    ):
        decode(edited, "edited.vck")


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("time", "x", "time is not a finite number"),
        ("time", float("nan"), "time is not a finite number"),
        ("counters", {"grid_steps": "1"}, "counters lacks"),
        ("states", "Plant", "states is not a list of names"),
        ("identity", {}, "identity lacks"),
        ("identity", [], "identity is not an object"),
        (
            "counters",
            {"grid_steps": -1, "communication_points": 101, "initialization_iterations": 1},
            "counters.grid_steps is not a whole number",
        ),
        ("extra", 1, "has unknown fields 'extra'"),
    ],
)
def test_ill_typed_header_fields_are_named(saved, field, value, words):
    _, data = saved
    header, payload = _split(data)
    header[field] = value
    with pytest.raises(ConfigurationError, match="damaged checkpoint: in its header") as error:
        decode(_signed(header, payload), "forged.vck")
    assert words in str(error.value)


def test_an_identity_without_components_or_with_bad_parameters_is_named(saved):
    _, data = saved
    header, payload = _split(data)
    for change, words in (
        (lambda i: i.pop("components"), "identity lacks components"),
        (lambda i: i.__setitem__("components", []), "identity.components is not a list"),
        (lambda i: i["parameters"]["Controller"].append(["Kp_t", "x", 1]), "not a list of [name, value]"),
        (lambda i: i["parameters"]["Controller"].append(["Kp_t", [1]]), "is not a Real, Integer"),
        (lambda i: i["parameters"].pop("Plant"), "identity.parameters lacks Plant"),
        (lambda i: i["components"][0].__setitem__("fmu_sha256", "x"), "is not a SHA-256"),
    ):
        forged = json.loads(json.dumps(header))
        change(forged["identity"])
        with pytest.raises(ConfigurationError) as error:
            decode(_signed(forged, payload), "forged.vck")
        assert words in str(error.value)


def test_deeply_nested_or_duplicated_json_is_refused(saved):
    _, data = saved
    header, payload = _split(data)
    deep = MAGIC + b'{"format": 2, "x": ' + b"[" * 200_000 + b"]" * 200_000 + b"}\n" + payload
    with pytest.raises(ConfigurationError, match="its header is not readable"):
        decode(deep, "deep.vck")
    text = json.dumps(header, sort_keys=True)
    twice = MAGIC + (text[:-1] + ', "time": 0.5}').encode() + b"\n" + payload
    with pytest.raises(ConfigurationError, match="its header is not readable"):
        decode(twice, "twice.vck")
    for top in (b"[]", b"2", b'"x"', b"null", b'{"format": [[[]]]}'):
        with pytest.raises(ConfigurationError):
            decode(MAGIC + top + b"\n" + payload, "top.vck")


def _npz_with(payload: bytes, name: str, member: bytes) -> bytes:
    """The payload with one .npy member's bytes replaced (stored, as ours are)."""
    out = io.BytesIO()
    with (
        zipfile.ZipFile(io.BytesIO(payload)) as source,
        zipfile.ZipFile(out, "w", zipfile.ZIP_STORED) as target,
    ):
        for info in source.infolist():
            target.writestr(info.filename, member if info.filename == name else source.read(info))
    return out.getvalue()


def _npy(shape: tuple, dtype: str = "<f8", data: bytes = b"") -> bytes:
    out = io.BytesIO()
    header = {"descr": dtype, "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_1_0(out, header)
    return out.getvalue() + data


@pytest.mark.parametrize(
    "member, words",
    [
        (_npy((10**12, 52)), "does not hold the (1000000000000, 52) its header says"),  # 416 TB asked
        (_npy((2**40, 2**40)), "does not hold"),
        (_npy((-8, -1), data=bytes(64)), "does not hold"),
        (_npy((8,), "|O"), "not a 2-D array of float64"),
        (_npy((8,), "<f8", bytes(64)), "not a 2-D array of float64"),
        (_npy((1, 8), ">f8", bytes(64)), "not a 2-D array of float64"),
        (b"\x93NUMPY\x09\x00garbage", "not a plain array"),
        (b"", "is not readable"),
    ],
)
def test_forged_payload_members_are_refused_before_any_allocation(saved, member, words):
    _, data = saved
    header, payload = _split(data)
    forged = _signed(header, _npz_with(payload, "rows.npy", member))
    with pytest.raises(ConfigurationError, match="damaged checkpoint") as error:
        decode(forged, "forged.vck")
    assert words in str(error.value)


def test_a_payload_that_does_not_fit_the_header_is_refused(saved):
    _, data = saved
    header, payload = _split(data)
    original = read_checkpoint(saved[0])
    rows = original.rows
    for changed, words in (
        (rows[:-1], "does not hold its communication points"),
        (rows[::-1].copy(), "not finite and increasing"),
        (np.where(np.arange(rows.shape[1]) == 0, np.nan, rows), "not finite and increasing"),
        (rows[:, :0].copy(), "does not hold its communication points"),
        (np.where(np.arange(rows.shape[1]) == 3, np.nan, rows), "a value that is not finite"),
    ):
        out = io.BytesIO()
        np.lib.format.write_array(out, changed)
        with pytest.raises(ConfigurationError, match="damaged checkpoint") as error:
            decode(_signed(header, _npz_with(payload, "rows.npy", out.getvalue())), "forged.vck")
        assert words in str(error.value)
    bomb = zipfile.ZipInfo("rows.npy")
    bomb.compress_type = zipfile.ZIP_DEFLATED
    out = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(payload)) as source, zipfile.ZipFile(out, "w") as target:
        for info in source.infolist():
            target.writestr(bomb if info.filename == "rows.npy" else info.filename, source.read(info))
    with pytest.raises(ConfigurationError, match="compressed|larger than the payload"):
        decode(_signed(header, out.getvalue()), "forged.vck")


def test_a_forged_checkpoint_that_does_not_fit_is_refused_before_the_folder_is_touched(
    archive, saved, tmp_path
):
    """A signed file whose arrays are well-formed but not this system's: refused before --out is
    claimed, so the earlier run in the folder stays as it was."""
    _, data = saved
    header, payload = _split(data)
    out = io.BytesIO()
    np.lib.format.write_array(out, np.zeros(3))
    forged = tmp_path / "forged.vck"
    forged.write_bytes(_signed(header, _npz_with(payload, "outputs/Real.npy", out.getvalue())))
    folder = tmp_path / "earlier"
    folder.mkdir()
    (folder / "results.csv").write_text("the earlier run's\n")
    argv = _run(archive, folder, "--from", str(forged))
    assert main(argv) == EXIT_BAD_INPUT
    assert (folder / "results.csv").read_text() == "the earlier run's\n"
    assert sorted(p.name for p in folder.iterdir()) == ["results.csv"]


def test_a_checkpoint_with_a_saved_gain_edited_out_of_its_header_is_refused(archive, tmp_path, capsys):
    """The attack of issue 27: a flight saved with Kp_t=30, its header edited to say the default,
    would fly the saved Kp_t=30 (in the FMU state) without a word. The checksum refuses it."""
    path = tmp_path / "gain.vck"
    run_scenario(ScenarioSpec(archive, stop_time=STOP, overrides=(GAIN,), checkpoints=((AT, path),)))
    header, payload = _split(path.read_bytes())
    pairs = header["identity"]["parameters"]["Controller"]
    header["identity"]["parameters"]["Controller"] = [p for p in pairs if p[0] != "Kp_t"]
    path.write_bytes(MAGIC + json.dumps(header, sort_keys=True).encode() + b"\n" + payload)
    out = tmp_path / "out"
    assert main(_run(archive, out, "--from", str(path))) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"vtol-cosim: error: {path}: damaged checkpoint: it does not match its checksum"
    assert not out.exists()


def test_a_mutant_that_decodes_flies_the_same_flight(archive, saved, tmp_path):
    """Other whitespace in the header changes no field: the same checkpoint, the same flight."""
    path, data = saved
    header_end = data.index(b"\n", len(MAGIC))
    spaced = data[:header_end].replace(b", ", b",  ") + data[header_end:]
    assert spaced != data
    mutant = tmp_path / "spaced.vck"
    mutant.write_bytes(spaced)
    flights = [
        run_scenario(ScenarioSpec(archive, stop_time=STOP, resume_from=source)) for source in (path, mutant)
    ]
    assert flights[0].result.values.tobytes() == flights[1].result.values.tobytes()


def test_the_old_format_is_refused_in_one_line(saved):
    _, data = saved
    old = data.replace(b'"format": 2', b'"format": 1', 1)
    with pytest.raises(ConfigurationError, match=r"checkpoint format 1; this vtol-cosim .* reads format 2"):
        decode(old, "old.vck")
    assert checkpoint_file.FORMAT == 2


def _refused(argv: list[str], capsys) -> str:
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("name", ["results.csv", "summary.json", "altitude.png", "results.mat", ".run.lock"])
def test_a_checkpoint_out_naming_the_runs_own_file_is_refused_before_the_flight(
    archive, tmp_path, capsys, name
):
    out = tmp_path / "out"
    argv = _run(archive, out, "--checkpoint-at", str(AT))
    err = _refused([*argv, "--checkpoint-out", str(out / name)], capsys)
    assert f"--checkpoint-out would replace the run's own {name}" in err
    assert not out.exists()  # refused before the folder was claimed: nothing flown, nothing replaced


def test_a_checkpoint_out_reaching_the_runs_files_through_a_link_is_refused(archive, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("the earlier run's\n")
    (tmp_path / "link").symlink_to(out)
    argv = _run(archive, out, "--checkpoint-at", str(AT))
    err = _refused([*argv, "--checkpoint-out", str(tmp_path / "link" / "results.csv")], capsys)
    assert "would replace the run's own results.csv" in err
    assert (out / "results.csv").read_text() == "the earlier run's\n"


@pytest.mark.parametrize(
    "make, words",
    [
        (lambda tmp: tmp / "out", "is the run's output folder"),
        (
            lambda tmp: (tmp / "a_folder").mkdir() or tmp / "a_folder",
            "--checkpoint-out is a folder, not a file",
        ),
        (lambda tmp: tmp / ("c" * 250), "the name of --checkpoint-out is too long"),
        (lambda tmp: tmp / "nowhere" / "at1.vck", "the folder of --checkpoint-out does not exist"),
        (lambda tmp: tmp / "out" / ".earlier-run" / "at1.vck", "inside its .earlier-run"),
        (lambda tmp: os.mkfifo(tmp / "fifo") or tmp / "fifo", "is a device, FIFO or socket"),
        (lambda tmp: (tmp / "stdout").symlink_to("/dev/null") or tmp / "stdout", "(or a link to one)"),
    ],
)
def test_a_checkpoint_out_that_cannot_be_written_is_refused_before_the_flight(
    archive, tmp_path, capsys, make, words
):
    (tmp_path / "out" / ".earlier-run").mkdir(parents=True)
    argv = _run(archive, tmp_path / "out", "--checkpoint-at", str(AT))
    target = make(tmp_path)
    kind = os.lstat(target).st_mode if os.path.lexists(target) else None
    err = _refused([*argv, "--checkpoint-out", str(target)], capsys)
    assert words in err
    assert (os.lstat(target).st_mode if os.path.lexists(target) else None) == kind  # still what it was
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [".earlier-run"]


def test_an_out_folder_near_path_max_is_refused_before_the_flight(archive, tmp_path, capsys):
    """4 075 characters: the folder fits PATH_MAX, results.mat's temporary name would not."""
    base = f"{tmp_path}/" + "/".join("d" * 200 for _ in range(19))
    out = Path(f"{base}/" + "e" * (4075 - len(base) - 1))
    assert len(str(out)) == 4075
    err = _refused(_run(archive, out), capsys)
    assert "the path of the output folder is too long" in err
    assert not (tmp_path / ("d" * 200)).exists()


@pytest.mark.parametrize("order", ["1", "2"])
def test_a_flight_with_input_extrapolation_continues_bit_for_bit(archive, tmp_path, order):
    """The extrapolation's history is in the checkpoint (and its settings in the identity): the
    continued flight is the uninterrupted one, results.csv byte for byte (without the history it
    differed by 0.30)."""
    releases = ("--set", "PayloadRelease.t_release_right=0.5", "--set", "PayloadRelease.t_release_left=1.5")
    common = ("--extrapolation", order, *releases)
    saved = tmp_path / "at1.vck"
    assert main(_run(archive, tmp_path / "whole", *common)) == 0
    assert (
        main(
            _run(
                archive,
                tmp_path / "saving",
                *common,
                "--checkpoint-at",
                str(AT),
                "--checkpoint-out",
                str(saved),
            )
        )
        == 0
    )
    assert read_checkpoint(saved).history[0].tolist() == [0.97, 0.98, 0.99]  # the last three pushed
    assert main(_run(archive, tmp_path / "continued", *common, "--from", str(saved))) == 0
    whole = (tmp_path / "whole" / "results.csv").read_bytes()
    assert (tmp_path / "continued" / "results.csv").read_bytes() == whole


def test_a_checkpoint_continued_with_other_extrapolation_is_refused(archive, saved, tmp_path, capsys):
    err = _refused(_run(archive, tmp_path / "out", "--extrapolation", "2", "--from", str(saved[0])), capsys)
    assert "taken with input extrapolation (order, lead, per input) none, this run has [2, 0.5, []]" in err
    assert not (tmp_path / "out").exists()


def test_a_saved_state_the_fmu_cannot_read_is_refused_and_the_earlier_run_kept(
    archive, saved, tmp_path, capsys
):
    """A signed checkpoint whose Plant state is zeros: the FMU refuses it when the run sets it, after
    --out was claimed; the run is refused (exit 2) naming the file, and the earlier run's files are
    put back as they were."""
    _, data = saved
    header, payload = _split(data)
    with zipfile.ZipFile(io.BytesIO(payload)) as source:
        state = source.read(f"state/{header['states'].index('Plant')}.npy")
    forged = tmp_path / "forged.vck"
    zeroed = state[:128] + bytes(len(state) - 128)
    forged.write_bytes(
        _signed(header, _npz_with(payload, f"state/{header['states'].index('Plant')}.npy", zeroed))
    )
    folder = tmp_path / "earlier"
    assert main(_run(archive, folder)) == 0
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    capsys.readouterr()
    err = _refused(_run(archive, folder, "--from", str(forged)), capsys)
    assert err.startswith(f"vtol-cosim: error: {forged}: Plant cannot take its saved state")
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before


def test_a_forged_checkpoint_whose_parameters_are_not_its_states_is_refused(archive, tmp_path, capsys):
    """A forger who signs again what he edits: the checksum holds, but a saved state carries the
    parameters it was saved with. Saved with Kp_t=30, listed without it: the run (the default
    Kp_t) reads Kp_t back from the restored Controller and refuses, the earlier run kept."""
    path = tmp_path / "gain.vck"
    run_scenario(ScenarioSpec(archive, stop_time=STOP, overrides=(GAIN,), checkpoints=((AT, path),)))
    header, payload = _split(path.read_bytes())
    pairs = header["identity"]["parameters"]["Controller"]
    header["identity"]["parameters"]["Controller"] = [p for p in pairs if p[0] != "Kp_t"]
    path.write_bytes(_signed(header, payload))
    folder = tmp_path / "earlier"
    assert main(_run(archive, folder)) == 0
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    capsys.readouterr()
    err = _refused(_run(archive, folder, "--from", str(path)), capsys)
    assert "Controller's saved state holds Kp_t = 30.0, this run" in err and str(path) in err
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before

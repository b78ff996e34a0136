"""Where builds go by default: the clone's fmus/ and ssp/ only when the command runs inside the
clone this package is installed from; from any other folder (another clone included) the cache."""

from __future__ import annotations

from pathlib import Path

import pytest
from vtol_cosim import paths


def test_inside_the_installed_clone_builds_go_to_its_fmus_and_ssp(monkeypatch: pytest.MonkeyPatch) -> None:
    assert paths.CHECKOUT is not None  # the tests run from a clone
    monkeypatch.chdir(paths.CHECKOUT / "docs")
    assert paths.build_dirs() == paths.BuildDirs(paths.CHECKOUT / "fmus", paths.CHECKOUT / "ssp")


def test_from_another_folder_or_clone_builds_go_to_the_users_cache(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    other_clone = tmp_path / "other-clone"
    (other_clone / "ssp").mkdir(parents=True)
    (other_clone / "pyproject.toml").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.chdir(other_clone)
    dirs = paths.build_dirs()
    assert dirs.fmus.parent == dirs.ssp.parent == paths.user_cache_root()
    assert dirs.fmus.is_relative_to(tmp_path / "cache" / "vtol-cosim")
    assert paths.build_dirs(Path("out")) == paths.BuildDirs(Path("out/fmus"), Path("out/ssp"))


def test_the_inputs_are_the_clones_own() -> None:
    assert paths.SYSTEM_SSD == paths.CHECKOUT / "ssp" / "SystemStructure.ssd"
    assert paths.WRAPPER_DIR == paths.CHECKOUT / "sources" / "vtol_fmus"


def test_build_help_names_the_default_folder(capsys: pytest.CaptureFixture[str]) -> None:
    from vtol_cosim.cli import main

    with pytest.raises(SystemExit) as exit_:
        main(["build", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert exit_.value.code == 0
    assert f"Default DIR: the clone vtol-cosim is installed from ({paths.CHECKOUT})" in text
    assert str(paths.user_cache_root()) in text


def test_fmi3_products_go_to_fmi3_folders_wherever_the_root_is() -> None:
    from vtol_cosim.build.fmus import output_dirs

    assert output_dirs(2, Path("out")) == (Path("out/fmus"), Path("out/ssp"))
    assert output_dirs(3, Path("out")) == (Path("out/fmus/fmi3"), Path("out/ssp/fmi3"))

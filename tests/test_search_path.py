"""One search path for every run-side command: --generated DIR, then $CSO_GENERATED_DIR,
./generated and the package's own (runtime/load/artifacts.py)."""

from __future__ import annotations

import importlib
import shutil
from pathlib import Path

import pytest

from cso_codegen.__main__ import COMMANDS
from cso_codegen.runtime.load.artifacts import ENV_GENERATED, find_artifacts, use_generated

ROOT = Path(__file__).resolve().parents[1]
RUN_SIDE = ("simulate", "check-trajectory", "experiment", "tune", "sweep", "animate")


def _argv(command: str, folder: str) -> list[str]:
    rest = {"experiment": ["init", "--robot", "two_link_planar"],
            "animate": [str(ROOT)], "check-trajectory": ["--robot", "two_link_planar"],
            }.get(command, ["--robot", "two_link_planar"])
    return [*rest, "--generated", folder]


@pytest.mark.parametrize("command", RUN_SIDE)
def test_every_run_side_command_refuses_a_generated_that_is_not_a_folder(command, tmp_path,
                                                                          capsys, monkeypatch):
    monkeypatch.delenv(ENV_GENERATED, raising=False)
    monkeypatch.chdir(tmp_path)
    module = importlib.import_module(COMMANDS[command][0])
    status = module.main(_argv(command, str(tmp_path / "nowhere")))
    assert status == 2
    assert f"--generated {tmp_path / 'nowhere'}: not a folder" in capsys.readouterr().err


def test_generated_is_searched_first(tmp_path, monkeypatch):
    """A robot derived with --out DIR is found there before ./generated's copy."""
    monkeypatch.delenv(ENV_GENERATED, raising=False)
    own = tmp_path / "mine"
    shutil.copytree(ROOT / "generated" / "two_link_planar", own / "two_link_planar")
    assert find_artifacts("two_link_planar").folder != own / "two_link_planar"
    use_generated(own)
    assert find_artifacts("two_link_planar").folder == (own / "two_link_planar").resolve()


def test_experiment_init_finds_a_robot_only_in_generated(tmp_path, monkeypatch, capsys):
    """The robot exists only in DIR (renamed copy): without --generated it is not found,
    with it `experiment init` writes its files."""
    import json

    monkeypatch.delenv(ENV_GENERATED, raising=False)
    monkeypatch.chdir(tmp_path)
    from cso_codegen.runtime.experiment import default_experiment

    assert default_experiment.main(["init", "--robot", "nowhere_arm"]) == 2
    assert "--generated DIR" in capsys.readouterr().err
    monkeypatch.setenv(ENV_GENERATED, str(tmp_path))  # restored after the test
    source = ROOT / "generated" / "two_link_planar"
    folder = tmp_path / "gen" / "two_link_planar"
    shutil.copytree(source, folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["robot"] == "two_link_planar"
    status = default_experiment.main(["init", "--robot", "two_link_planar", "--generated",
                                      str(tmp_path / "gen"), "--out", str(tmp_path)])
    assert status == 0
    assert (tmp_path / "two_link_planar_experiment.toml").is_file()

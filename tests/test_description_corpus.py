"""The corpus of bad descriptions and URDFs: each case is refused with its exact message.

tests/corpus/descriptions/NAME.json holds the expected exit status and message of
``python -m derive --spec FILE``; FILE is NAME.toml or NAME.urdf beside it, or the
``spec`` the JSON names (relative to the corpus folder). ``{dir}`` in a message stands
for the corpus folder. Nothing may be written.
"""

from __future__ import annotations

import itertools
import json
import re
import tomllib
from pathlib import Path

import pytest
from toolchain import needs_compiler

from derive.__main__ import main

CORPUS = Path(__file__).parent / "corpus" / "descriptions"
CASES = sorted(p.stem for p in CORPUS.glob("*.json"))


def spec_of(name: str, entry: dict) -> Path:
    if "spec" in entry:
        spec = Path(entry["spec"])
        return spec if spec.is_absolute() else CORPUS / spec
    (found,) = [p for p in CORPUS.glob(f"{name}.*") if p.suffix in (".toml", ".urdf")]
    return found


@pytest.mark.parametrize("name", CASES)
def test_bad_description_is_refused_with_its_message(name, tmp_path, capsys):
    entry = json.loads((CORPUS / f"{name}.json").read_text(encoding="utf-8"))
    out = tmp_path / "out"
    status = main(["--spec", str(spec_of(name, entry)), "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert status == entry["exit"], captured.err
    assert captured.err == "error: " + entry["message"].replace("{dir}", str(CORPUS)) + "\n"
    assert not out.exists(), "a refused description wrote output"


def test_corpus_has_every_case_once():
    inputs = {p for p in CORPUS.iterdir() if p.suffix in (".toml", ".urdf")}
    used = [spec_of(name, json.loads((CORPUS / f"{name}.json").read_text()))
            for name in CASES]
    assert inputs == {p for p in used if p.parent == CORPUS} and len(used) == len(set(used)), \
        "an input without expectation, or an expectation without input"


@needs_compiler
def test_every_allowed_title_character_is_inert_in_every_sink(tmp_path):
    """The title's whole character set, through C comments (both headers compile under
    -Werror, the comment holds it verbatim), Markdown (its own line, verbatim) and JSON."""
    import shutil
    import subprocess

    from derive.__main__ import _Clock, generate
    from derive.fields import TEXT_CHARACTERS

    specials = "".join(sorted(c for c in TEXT_CHARACTERS if not c.isalnum()))
    title = f"Sink test {specials} end"
    data = Path(__file__).parent / "data" / "urdf"
    shutil.copy(data / "TwoDofs.urdf", tmp_path)
    text = (data / "twodofs.toml").read_text()
    (tmp_path / "twodofs.toml").write_text(
        "\n".join(f"title = {json.dumps(title)}" if line.startswith("title") else line
                  for line in text.splitlines()))
    files = generate([tmp_path / "twodofs.toml"], _Clock(quiet=True))["twodofs"]
    assert json.loads(files["manifest.json"])["title"] == title
    for name in ("README.md", "MODEL.md"):
        assert any(line.startswith(title + ".") for line in files[name].decode().splitlines())
    for header in ("twodofs_flat.h", "twodofs_cso.h"):
        assert f" * {title}\n" in files[header].decode()
    for name, content in files.items():
        (tmp_path / name).write_bytes(content)
    for header in ("twodofs_flat.h", "twodofs_cso.h"):
        subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                        "-fsyntax-only", "-I", str(tmp_path), "-x", "c", str(tmp_path / header)],
                       check=True)


def test_a_long_urdf_robot_name_is_shortened_with_a_notice(tmp_path):
    """Issue 26, point 11: a 240-character name gave a CasADi stream error; a TOML name is
    refused (corpus), a bare URDF's <robot name> is cut to MAX_ROBOT_NAME, and said."""
    import re

    from derive.description import load_description
    from derive.fields import MAX_ROBOT_NAME

    text = (Path(__file__).parent / "data" / "urdf" / "TwoDofs.urdf").read_text()
    long_name = "arm" * 90
    (tmp_path / "long.urdf").write_text(re.sub(r'<robot\s+name="[^"]*"',
                                               f'<robot name="{long_name}"', text, count=1))
    (tmp_path / "long.toml").write_text((Path(__file__).parent / "data" / "urdf"
                                         / "twodofs.toml").read_text()
                                        .replace("TwoDofs.urdf", "long.urdf"))
    desc = load_description(tmp_path / "long.toml")
    assert desc.name == long_name[:MAX_ROBOT_NAME]
    assert any(f"using {desc.name!r}" in n for n in desc.notices), desc.notices


# --- every refusal's advice, followed, derives ---------------------------------------------

#: what a placeholder of an advice (``v_max``) is replaced with when the walk follows it
PLACEHOLDERS = {"[lower, upper]": "[-2.5, 2.5]", "v_max": "2.0", "k (effort per volt)": "1.0",
                "r (kg m^2)": "0.01"}
ADVICE = re.compile(r"robot\.lock = \{ (?P<lock>[A-Za-z0-9_.-]+) = (?P<value>[-0-9.e]+) \}"
                    r"|robot\.tool_link = '(?P<tool>[^']+)'"
                    r"|\[\[joints\]\] (?P<joint>name = \"[^\"]+\""
                    r"(?:; [a-z_]+ = (?:\[[^\]]*\]|\w+(?: \([^)]*\))?))*)"
                    r"|give (?P<field>torque_per_volt) in the TOML \[\[joints\]\]")
POSE = ["px", "py", "pz", "roll", "pitch", "yaw"]


def suggestions(message: str) -> list[dict]:
    """The concrete ways on that a refusal names: a lock, a tool link, joint lines."""
    out = []
    for m in ADVICE.finditer(message):
        if m["lock"]:
            out.append({"lock": (m["lock"], float(m["value"]))})
        elif m["tool"]:
            out.append({"tool_link": m["tool"]})
        elif m["joint"]:
            lines = m["joint"].split("; ")
            for old, new in PLACEHOLDERS.items():
                lines = [line.replace(old, new) for line in lines]
            out.append({"joint": lines})
        else:
            joint = re.search(r"joint '([^']+)'", message)[1]
            out.append({"joint": [f'name = "{joint}"', "torque_per_volt = 1.0"]})
    return out


def followed(spec: Path, advice: dict, task: list[str], folder: Path) -> Path:
    """``spec`` (a TOML, or a bare URDF wrapped in one) with ``advice`` applied."""
    if spec.suffix == ".urdf":
        robot = {"name": "walked", "title": "advice followed", "chain": "urdf",
                 "urdf": str(spec)}
        joints = []
    else:
        data = tomllib.loads(spec.read_text())
        robot, joints = data["robot"], data.get("joints", [])
        robot["urdf"] = str((spec.parent / robot["urdf"]).resolve())
    robot.update(task=task, gravity=9.81, gravity_direction=[0, 0, -1])
    if "lock" in advice:
        robot["lock"] = {**robot.get("lock", {}), advice["lock"][0]: advice["lock"][1]}
    if "tool_link" in advice:
        robot["tool_link"] = advice["tool_link"]
    text = "[robot]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in robot.items())
    for table in joints:
        text += "[[joints]]\n" + "".join(f"{k} = {_toml(v)}\n" for k, v in table.items())
    if "joint" in advice:
        text += "[[joints]]\n" + "\n".join(advice["joint"]) + "\n"
    out = folder / "walked.toml"
    out.write_text(text)
    return out


def _toml(value) -> str:
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    return json.dumps(value)


WALKED = [name for name in CASES
          if suggestions(json.loads((CORPUS / f"{name}.json").read_text())["message"])]


@pytest.mark.parametrize("name", WALKED)
def test_every_suggestion_of_a_refusal_leads_to_a_derive(name, tmp_path, capsys):
    """Each concrete way on that a refusal names (a lock, a tool link, the [[joints]]
    lines with their placeholders filled in) is applied to the case, with a task of as
    many pose coordinates as the arm then has joints, and derives; a refusal met on the
    way that names further lines (the next joint of a SolidWorks file) is followed too."""
    entry = json.loads((CORPUS / f"{name}.json").read_text(encoding="utf-8"))
    spec = spec_of(name, entry)
    for advice in suggestions(entry["message"]):
        applied = [advice]
        for _ in range(8):
            walked, message = _derive_with_fitting_task(spec, applied, tmp_path, capsys)
            if walked:
                break
            more = [a for a in suggestions(message) if "joint" in a]
            assert more, f"{name}: following {advice} was refused: {message}"
            applied.append(more[0])
        assert walked, f"{name}: following {advice} did not derive"


def _derive_with_fitting_task(spec: Path, applied: list, folder: Path, capsys):
    """(True, "") once the advice derives with a task of n pose coordinates, n the arm's
    joint count (the first combinations of px … yaw in turn, while J is singular for
    all of a choice: the task is the user's, not the advice's); else (False, the
    refusal met)."""
    from derive import DescriptionError, load_description

    message = ""
    for n in range(1, 7):
        try:
            load_description(_applied(spec, applied, POSE[:n], folder))
            break
        except DescriptionError as exc:
            message = str(exc)
            if not ("task" in message and "coordinates" in message):
                return False, message
    else:
        return False, message
    for task in list(itertools.combinations(POSE, n))[:15]:
        path = _applied(spec, applied, list(task), folder)
        status = main(["--spec", str(path), "--out", str(folder / "out"), "--quiet"])
        message = capsys.readouterr().err
        if status == 0:
            return True, ""
        if "singular at all" not in message:
            return False, message
    return False, message


def _applied(spec: Path, applied: list, task: list[str], folder: Path) -> Path:
    path = followed(spec, applied[0], task, folder)
    for advice in applied[1:]:
        path.write_text(path.read_text() + "[[joints]]\n" + "\n".join(advice["joint"]) + "\n")
    return path

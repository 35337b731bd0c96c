"""The corpus of bad descriptions and URDFs: each case is refused with its exact message.

tests/corpus/descriptions/NAME.json holds the expected exit status and message of
``python -m derive --spec FILE``; FILE is NAME.toml or NAME.urdf beside it, or the
``spec`` the JSON names (relative to the corpus folder). ``{dir}`` in a message stands
for the corpus folder. Nothing may be written.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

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
    inputs = {p.stem for p in CORPUS.iterdir() if p.suffix in (".toml", ".urdf")}
    listed = {name for name in CASES
              if "spec" not in json.loads((CORPUS / f"{name}.json").read_text())}
    assert inputs == listed, "an input without expectation, or an expectation without input"

"""The title in the exported URDF, MJCF and TOML wrapper (issue 26, point 9): an XML
comment cannot hold ``--``, so a title with one made both XML files malformed (and then
animate failed on the URDF). Every allowed title character, dashes in runs included,
through every export sink."""

from __future__ import annotations

import json
import shutil
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from derive.description import load_description
from derive.export import export_files, xml_comment
from derive.fields import TEXT_CHARACTERS

DATA = Path(__file__).parent / "data" / "urdf"
SPECIALS = "".join(sorted(c for c in TEXT_CHARACTERS if not c.isalnum()))
TITLES = [f"Sink test {SPECIALS} end", "a--b", "---", "ends with -", "-- starts", "a - - b",
          SPECIALS * 3, "".join(sorted(TEXT_CHARACTERS))]


def described(tmp_path: Path, title: str):
    shutil.copy(DATA / "TwoDofs.urdf", tmp_path)
    text = (DATA / "twodofs.toml").read_text()
    (tmp_path / "twodofs.toml").write_text(
        "\n".join(f"title = {json.dumps(title)}" if line.startswith("title") else line
                  for line in text.splitlines()) + "\n")
    return load_description(tmp_path / "twodofs.toml")


@pytest.mark.parametrize("title", TITLES)
def test_every_title_character_is_inert_in_every_export_sink(tmp_path, title):
    from cso_codegen.runtime.show.animate import Chain

    desc = described(tmp_path, title)
    files = export_files(desc)
    out = tmp_path / "out"
    out.mkdir()
    for name, data in files.items():
        (out / name).write_bytes(data)
    for name in ("twodofs.urdf", "twodofs.mjcf.xml"):
        ET.parse(out / name)  # well-formed XML
        comment = files[name].decode().split("<!--", 1)[1].split("-->", 1)[0]
        assert "--" not in comment and not comment.endswith("-")
        # the title is there, readable: the same text with dashes spaced
        assert xml_comment(title).replace("&amp;", "&") in comment.replace("&amp;", "&")
    Chain.from_urdf(out / "twodofs.urdf")  # what animate reads
    wrapper = tomllib.loads(files["twodofs_urdf.toml"].decode())
    assert wrapper["robot"]["title"] == title  # whole, as given
    assert load_description(out / "twodofs_urdf.toml").title == title


def test_the_comment_rule():
    assert xml_comment("a--b") == "a- -b"
    assert xml_comment("---") == "- - - "
    assert xml_comment("x & y") == "x &amp; y"

"""Fuzzing the TOML and URDF readers: a description or a DescriptionError, nothing else.

Hypothesis mutates valid inputs (the shipped planar, DH and URDF descriptions and a
published URDF): leaves replaced by values of any type, keys dropped or added, XML
attributes replaced by arbitrary text, elements dropped or duplicated, raw bytes. The
reader must return a RobotDescription or raise DescriptionError (never another
exception) and must open no file for writing.
"""

from __future__ import annotations

import builtins
import io
import tomllib
import xml.etree.ElementTree as ET
from functools import partial
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import derive
from derive import DescriptionError, RobotDescription
from derive.description import parse_description

ROBOTS = Path(derive.__file__).parent / "robots"
DATA = Path(__file__).parent / "data" / "urdf"
SPECS = {"two_link_planar": ROBOTS / "two_link_planar.toml", "a465": ROBOTS / "a465.toml",
         "rrp_arm": ROBOTS / "rrp_arm.toml", "panda_locked": DATA / "panda_locked.toml"}
TOMLS = {name: tomllib.loads(path.read_text()) for name, path in SPECS.items()}
URDFS = {"rrp_arm": (ROBOTS / "rrp_arm.urdf").read_bytes(),
         "twodofs": (DATA / "TwoDofs.urdf").read_bytes()}
FUZZ = settings(max_examples=120, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

leaves = (st.none() | st.booleans() | st.integers(-10**20, 10**20)
          | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12)
          | st.lists(st.floats(-1e3, 1e3), max_size=7))
values = st.recursive(leaves, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=8)


@pytest.fixture(autouse=True)
def no_writes(monkeypatch):
    """Any open() for writing during a read fails the test."""
    real = builtins.open

    def guarded(file, mode="r", *args, **kwargs):
        assert not set(mode) & set("wax+"), f"the reader opened {file!r} for writing"
        return real(file, mode, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", guarded)
    monkeypatch.setattr(io, "open", guarded)


def outcome(read, *args):
    """Run a reader; anything but a description or a DescriptionError fails."""
    try:
        result = read(*args)
    except DescriptionError as exc:
        assert str(exc).startswith(f"{exc.source}: {exc.field}: ")
        return exc
    assert isinstance(result, RobotDescription)
    return result


def paths(tree, prefix=()):
    """Every (path, value) of nested dicts and lists."""
    yield prefix, tree
    items = tree.items() if isinstance(tree, dict) else (
        enumerate(tree) if isinstance(tree, list) else ())
    for key, value in items:
        yield from paths(value, prefix + (key,))


def mutated(data, path, action, value):
    import copy

    data = copy.deepcopy(data)
    if not path:
        return value
    parent = data
    for key in path[:-1]:
        parent = parent[key]
    if action == "replace" or isinstance(parent, list):
        parent[path[-1]] = value
    elif action == "drop":
        del parent[path[-1]]
    else:
        parent[f"{path[-1]}_x"] = value
    return data


@settings(FUZZ, max_examples=400)
@given(name=st.sampled_from(sorted(TOMLS)), pick=st.integers(0, 10**6),
       action=st.sampled_from(["replace", "drop", "add"]), value=values)
def test_toml_reader_returns_a_description_or_a_named_error(name, pick, action, value):
    data = TOMLS[name]
    everything = list(paths(data))
    path, _ = everything[pick % len(everything)]
    source = str(SPECS[name])  # a URDF wrapper finds its URDF beside it
    outcome(parse_description, mutated(data, path, action, value), source)


def xml_mutated(raw: bytes, pick: int, action: str, text: str) -> bytes:
    root = ET.fromstring(raw)
    elements = list(root.iter())
    element = elements[pick % len(elements)]
    attributes = sorted(element.attrib)
    if action == "attribute" and attributes:
        element.set(attributes[pick % len(attributes)], text)
    elif action == "drop" and element is not root:
        parent = next(p for p in root.iter() if element in list(p))
        parent.remove(element)
    elif action == "duplicate" and element is not root:
        parent = next(p for p in root.iter() if element in list(p))
        parent.append(element)
    else:
        element.set(text or "x", "1") if text.isidentifier() else None
    return ET.tostring(root)


@FUZZ
@given(name=st.sampled_from(sorted(URDFS)), pick=st.integers(0, 10**6),
       action=st.sampled_from(["attribute", "drop", "duplicate", "new"]),
       text=st.text(max_size=16))
def test_urdf_reader_returns_a_description_or_a_named_error(name, pick, action, text):
    raw = xml_mutated(URDFS[name], pick, action, text)
    source = str(DATA / f"{name}.urdf")
    robot = {"title": "fuzz", "chain": "urdf", "urdf": f"{name}.urdf", "gravity": 9.81,
             "gravity_direction": [0, 0, -1]}
    outcome(partial(parse_description, urdf_raw=raw, bare=True), {"robot": robot}, source)
    task = "spatial_position" if name == "rrp_arm" else "planar_position"
    wrapped = dict(robot, name="fuzz", task=task)
    outcome(partial(parse_description, urdf_raw=raw), {"robot": wrapped}, source)


@FUZZ
@given(raw=st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_raw_bytes_as_urdf_or_toml(raw, tmp_path_factory):
    folder = tmp_path_factory.mktemp("raw")
    for suffix in (".urdf", ".toml"):
        path = folder / f"x{suffix}"
        with io.FileIO(path, "w") as stream:  # the test writes; the reader must not
            stream.write(raw)
        outcome(derive.load_description, path)

"""The payload's gravity vector in task position coordinates comes from the manifest
(runtime never reads descriptions): its size, its direction, and each coordinate by name."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from cso_codegen.runtime.experiment.scenarios import gravity_vector
from cso_codegen.runtime.load.artifacts import ArtifactError


def fake_robot(coordinates, direction, g=9.81):
    manifest = {
        "functions": [{"name": "fk", "outputs": [
            {"unit": "[" + ", ".join("m" if c.startswith("p") else "rad"
                                     for c in coordinates) + "]"}]}],
        "task_coordinates": [{"name": c} for c in coordinates],
        "parameters": {"gravity": [{"value": g}]},
        "plant": {} if direction is None else {"gravity_direction": direction},
    }
    return SimpleNamespace(name="fake", manifest=manifest)


def test_each_position_coordinate_takes_its_own_axis():
    robot = fake_robot(["pz", "px", "roll"], [0.0, 0.0, -1.0], g=9.0)
    np.testing.assert_array_equal(gravity_vector(robot), [-9.0, 0.0])
    robot = fake_robot(["px", "py", "pz"], [0.0, -1.0, 0.0])
    np.testing.assert_array_equal(gravity_vector(robot), [0.0, -9.81, 0.0])


def test_an_old_manifest_without_the_direction_is_refused():
    with pytest.raises(ArtifactError, match="plant.gravity_direction"):
        gravity_vector(fake_robot(["px", "py"], None))


def test_the_shipped_manifests_carry_their_descriptions_direction():
    import derive
    from cso_codegen import load_robot

    for name, path in derive.shipped_descriptions().items():
        desc = derive.load_description(path)
        robot = load_robot(name, backend="serialized")
        assert robot.manifest["plant"]["gravity_direction"] == list(desc.gravity_direction)

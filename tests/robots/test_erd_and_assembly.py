"""Finding example-robot-data's data, and assembling URDFs (paths, cut, names)."""

from __future__ import annotations

import importlib.metadata
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from h2r.errors import H2RError
from h2r.robots import erd, load_robot
from h2r.robots.assembly import MOUNT_JOINT, Pose, UrdfPart, assemble_urdf


def test_robots_dir_holds_the_arm_descriptions():
    folder = erd.robots_dir()
    assert folder.name == "robots"
    for name in ("panda_description", "xarm_description", "ur_description", "allegro_hand_description"):
        assert (folder / name).is_dir()


def test_missing_distribution_says_how_to_install(monkeypatch):
    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    erd.robots_dir.cache_clear()
    try:
        with pytest.raises(H2RError, match="pip install 'example-robot-data>=5.0'"):
            erd.robots_dir()
    finally:
        monkeypatch.undo()
        erd.robots_dir.cache_clear()


def test_assembled_urdf_has_absolute_existing_meshes_and_no_gripper_on_the_inspire_arm():
    robot = load_robot("panda_inspire")
    root = ET.fromstring(robot.urdf_xml)
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and all(Path(m).is_absolute() and Path(m).is_file() for m in meshes)
    links = {link.get("name") for link in root.iter("link")}
    assert "panda_link8" in links and not links & {"panda_hand", "panda_leftfinger", "panda_rightfinger"}
    mount = next(j for j in root.iter("joint") if j.get("name") == MOUNT_JOINT)
    assert (mount.find("parent").get("link"), mount.find("child").get("link")) == ("panda_link8", "hand_base_link")


def test_name_clash_between_arm_and_hand_is_an_error():
    panda = erd.erd_path("panda_description/urdf/panda.urdf")
    with pytest.raises(H2RError, match="share link/joint names"):
        assemble_urdf("twice", UrdfPart(panda, cut_below="panda_link8"), UrdfPart(panda, root_link="panda_link7"),
                      Pose(), Pose())


def test_missing_mesh_names_the_file(tmp_path):
    urdf = tmp_path / "hand.urdf"
    urdf.write_text('<robot name="h"><link name="base"><visual><geometry><mesh filename="meshes/gone.stl"/>'
                    "</geometry></visual></link></robot>")
    panda = erd.erd_path("panda_description/urdf/panda.urdf")
    with pytest.raises(H2RError, match="gone.stl"):
        assemble_urdf("x", UrdfPart(panda, cut_below="panda_link8"), UrdfPart(urdf), Pose(), Pose())

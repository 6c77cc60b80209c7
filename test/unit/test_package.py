"""apf_explorer.package.package_path(): rospkg's answer, resolved, or the source tree when
ROS_PACKAGE_PATH does not know the package; and it is the only way src/ finds the
package (no chains of os.path.dirname(__file__))."""
import os
import re
import xml.etree.ElementTree as ET

import pytest

from apf_explorer import package

SOURCE_TREE = os.path.realpath(os.path.join(os.path.dirname(__file__), "..", ".."))


@pytest.fixture
def fresh(monkeypatch):
    """package_path() with an empty cache, restored afterwards."""
    package.package_path.cache_clear()
    yield monkeypatch
    package.package_path.cache_clear()


def test_package_path_holds_this_package():
    path = package.package_path()
    assert ET.parse(os.path.join(path, "package.xml")).getroot().findtext("name") == "apf_explorer"
    assert os.path.isfile(os.path.join(path, "config", "navigation.yaml"))


def test_falls_back_to_the_source_tree_without_ros_package_path(fresh):
    fresh.setenv("ROS_PACKAGE_PATH", "")
    assert package.package_path() == SOURCE_TREE


def test_takes_rospkg_s_answer_resolved(fresh, tmp_path):
    os.symlink(SOURCE_TREE, str(tmp_path / "apf_explorer"))      # as catkin's src/ symlink
    fresh.setenv("ROS_PACKAGE_PATH", str(tmp_path))
    assert package.package_path() == SOURCE_TREE


def test_an_installed_package_elsewhere_wins_over_the_source_tree(fresh, tmp_path):
    share = tmp_path / "share" / "apf_explorer"
    share.mkdir(parents=True)
    (share / "package.xml").write_text(
        '<package format="2"><name>apf_explorer</name><version>0.0.0</version>'
        '<description>x</description><maintainer email="a@b.c">a</maintainer>'
        '<license>x</license></package>')
    fresh.setenv("ROS_PACKAGE_PATH", str(tmp_path / "share"))
    assert package.package_path() == os.path.realpath(str(share))


def test_src_finds_the_package_only_through_package_path():
    src = os.path.join(SOURCE_TREE, "src", "apf_explorer")
    chain = re.compile(r"os\.path\.dirname\(\s*os\.path\.dirname\(")
    offenders = []
    for root, _, files in os.walk(src):
        for name in files:
            path = os.path.join(root, name)
            if name.endswith(".py") and path != package.__file__.replace(".pyc", ".py"):
                with open(path) as fh:
                    if chain.search(fh.read()):
                        offenders.append(os.path.relpath(path, SOURCE_TREE))
    assert not offenders

"""package://NAME/PATH locations: installed cmeel packages, ROS_PACKAGE_PATH, and what a missing one says."""

from __future__ import annotations

import pytest

from safeqp_cli.config import RobotConfig, config_from_text
from safeqp_cli.packages import PackageNotFound, resolve_package_url
from safeqp_cli.robot import RobotModelError, load_robot

UR5 = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"


def test_an_installed_cmeel_package_resolves_and_the_config_keeps_the_url():
    path = resolve_package_url(UR5)
    assert path.is_file() and path.name == "ur5_robot.urdf"
    config = config_from_text(f"robot: {{urdf: '{UR5}'}}")
    assert config.robot.urdf == UR5 and f"urdf: {UR5}" in config.to_yaml()  # portable: no machine path stored


def test_ros_package_path_is_searched(tmp_path, monkeypatch):
    (tmp_path / "my_robot" / "urdf").mkdir(parents=True)
    (tmp_path / "my_robot" / "urdf" / "arm.urdf").write_text("<robot name='x'/>")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path))
    assert resolve_package_url("package://my_robot/urdf/arm.urdf") == tmp_path / "my_robot" / "urdf" / "arm.urdf"


def test_a_missing_package_or_file_says_what_to_install_or_where_it_looked(monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    with pytest.raises(PackageNotFound, match="package no-such-package is not installed"):
        resolve_package_url("package://no-such-package/a.urdf")
    with pytest.raises(PackageNotFound, match="no such file; looked in .*example-robot-data"):
        resolve_package_url("package://example-robot-data/robots/none.urdf")
    with pytest.raises(PackageNotFound, match="not of the form"):
        resolve_package_url("package://example-robot-data")
    with pytest.raises(RobotModelError, match="robot.urdf: package://nope/x.urdf"):
        load_robot(RobotConfig(urdf="package://nope/x.urdf"))

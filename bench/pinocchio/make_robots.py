"""Writes robots/panda/panda.urdf and robots/ur5/ur5.urdf from the URDFs of
the `example-robot-data` package: kinematics, inertia, limits and joint
dynamics only (no meshes, visuals, collisions, Gazebo or transmission tags).

    pip download example-robot-data --no-deps -d /tmp/erd && unzip /tmp/erd/*.whl -d /tmp/erd
    python3 bench/pinocchio/make_robots.py /tmp/erd/cmeel.prefix/share/example-robot-data/robots

Run from the repository root. Pure standard library."""

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

KEEP_LINK = {"inertial"}
KEEP_JOINT = {"origin", "parent", "child", "axis", "limit", "dynamics", "mimic"}


def strip(src: Path, dst: Path, note: str) -> None:
    robot = ET.parse(src).getroot()
    out = ET.Element("robot", {"name": robot.get("name")})
    for el in robot:
        if el.tag == "link":
            link = ET.SubElement(out, "link", {"name": el.get("name")})
            for child in el:
                if child.tag in KEEP_LINK:
                    link.append(child)
        elif el.tag == "joint":
            joint = ET.SubElement(out, "joint", {"name": el.get("name"), "type": el.get("type")})
            for child in el:
                if child.tag in KEEP_JOINT:
                    joint.append(child)
    ET.indent(out, space="  ")
    text = ET.tostring(out, encoding="unicode")
    dst.parent.mkdir(parents=True, exist_ok=True)
    dst.write_text(f'<?xml version="1.0"?>\n<!-- {note} -->\n{text}\n')
    print(f"{dst}: {sum(1 for e in out if e.tag == 'joint')} joints, {sum(1 for e in out if e.tag == 'link')} links")


def main() -> None:
    root = Path(sys.argv[1])
    strip(
        root / "panda_description/urdf/panda.urdf",
        Path("robots/panda/panda.urdf"),
        "Franka Emika Panda with hand, from example-robot-data 6.0.0 (panda_description, Apache-2.0, see LICENSE);"
        " kinematics, inertia, limits and joint dynamics only, written by bench/pinocchio/make_robots.py",
    )
    strip(
        root / "ur_description/urdf/ur5_robot.urdf",
        Path("robots/ur5/ur5.urdf"),
        "Universal Robots UR5, from example-robot-data 6.0.0 (ur_description, upstream ros-industrial/universal_robot, BSD, see LICENSE);"
        " kinematics, inertia, limits and joint dynamics only, written by bench/pinocchio/make_robots.py",
    )


if __name__ == "__main__":
    main()

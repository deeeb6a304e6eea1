"""Generate the cell's URDFs: ``ur5e.urdf``, ``fourpin_gripper.urdf``, ``ur5e_fourpin.urdf``.

Run ``python urdf/generate.py`` after changing ``config/gripper.yaml`` or the gripper part of
``config/sim.yaml``; ``tests/test_sim_urdf.py`` fails while the tracked files are stale.

UR5e: link frames follow the official DH table exactly (frame i-1 -> joint i rotates about
z, then Tz(d_i) Tx(a_i) Rx(alpha_i) into the next joint), so ``base_link`` is DH frame 0
and ``tool0`` is the flange; joint names and limits are those of the UR driver; masses are
UR's published link masses; inertias are those of the primitive collision cylinders.

Four-pin gripper (paper Fig. 1): a housing on the flange, {G} at its bottom (the in-hand
camera ``camera_link`` sits at the origin of {G}, looking along +z_G); per palm a prismatic
centre axis along +-y (position q/2, the force-limited DC motor) carrying two pins on
prismatic axes along x whose positions are the pins' x coordinates in {G}
(r/2 -+ p1/2 on palm 1, -r/2 -+ p2/2 on palm 2): the palm gear and the belt carriage
compose into one slide per pin, which keeps the kinematic chain short (a chain of light
slides in series is what PyBullet's solver holds worst).
All lengths in metres, masses in kilograms.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

from fourpin import config  # noqa: E402

# name, d, a, alpha (UR5e official DH)
UR5E_DH = (
    ("shoulder_pan_joint", 0.1625, 0.0, math.pi / 2),
    ("shoulder_lift_joint", 0.0, -0.425, 0.0),
    ("elbow_joint", 0.0, -0.3922, 0.0),
    ("wrist_1_joint", 0.1333, 0.0, math.pi / 2),
    ("wrist_2_joint", 0.0997, 0.0, -math.pi / 2),
    ("wrist_3_joint", 0.0996, 0.0, 0.0),
)
UR5E_LINKS = ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
              "wrist_2_link", "wrist_3_link")
UR5E_MASS = {"base_link": 4.0, "shoulder_link": 3.761, "upper_arm_link": 8.058,
             "forearm_link": 2.846, "wrist_1_link": 1.37, "wrist_2_link": 1.3,
             "wrist_3_link": 0.365}
UR5E_EFFORT = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)  # N m
UR5E_VELOCITY = 3.1416  # rad/s (180 deg/s)
UR5E_LIMIT = (2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi)
# collision cylinder per link: radius, then the segment it spans in the link frame
UR5E_RADIUS = {"base_link": 0.075, "shoulder_link": 0.06, "upper_arm_link": 0.054,
               "forearm_link": 0.04, "wrist_1_link": 0.038, "wrist_2_link": 0.038,
               "wrist_3_link": 0.032}


def _f(v: float) -> str:
    return f"{v:.10g}"


def _xyz(v: tuple[float, float, float]) -> str:
    return " ".join(_f(c) for c in v)


def _cylinder_inertial(mass: float, radius: float, length: float,
                       centre: tuple[float, float, float], rpy: tuple[float, float, float]) -> str:
    ixx = mass * (3 * radius**2 + length**2) / 12
    izz = mass * radius**2 / 2
    return (f'    <inertial><origin xyz="{_xyz(centre)}" rpy="{_xyz(rpy)}"/>'
            f'<mass value="{_f(mass)}"/>'
            f'<inertia ixx="{_f(ixx)}" iyy="{_f(ixx)}" izz="{_f(izz)}" ixy="0" ixz="0" iyz="0"/>'
            f'</inertial>\n')


def _box_inertial(mass: float, size: tuple[float, float, float],
                  centre: tuple[float, float, float]) -> str:
    x, y, z = size
    return (f'    <inertial><origin xyz="{_xyz(centre)}" rpy="0 0 0"/><mass value="{_f(mass)}"/>'
            f'<inertia ixx="{_f(mass * (y*y + z*z) / 12)}" iyy="{_f(mass * (x*x + z*z) / 12)}" '
            f'izz="{_f(mass * (x*x + y*y) / 12)}" ixy="0" ixz="0" iyz="0"/></inertial>\n')


def _geometry(kind: str, shape: str, centre: tuple[float, float, float],
              rpy: tuple[float, float, float], material: str | None = None) -> str:
    mat = f'<material name="{material}"/>' if material else ""
    return (f'    <{kind}><origin xyz="{_xyz(centre)}" rpy="{_xyz(rpy)}"/>'
            f'<geometry>{shape}</geometry>{mat}</{kind}>\n')


def _cylinder_link(name: str, mass: float, radius: float, start: tuple[float, float, float],
                   end: tuple[float, float, float], material: str, collide: bool = True) -> str:
    """A link whose geometry is one cylinder from ``start`` to ``end`` (axis along x or z)."""
    length = math.dist(start, end)
    centre = tuple((s + e) / 2 for s, e in zip(start, end, strict=True))
    along_x = abs(end[0] - start[0]) > 1e-9
    rpy = (0.0, math.pi / 2, 0.0) if along_x else (0.0, 0.0, 0.0)
    shape = f'<cylinder radius="{_f(radius)}" length="{_f(length)}"/>'
    body = _cylinder_inertial(mass, radius, length, centre, rpy)
    body += _geometry("visual", shape, centre, rpy, material)
    if collide:
        body += _geometry("collision", shape, centre, rpy)
    return f'  <link name="{name}">\n{body}  </link>\n'


def _joint(name: str, kind: str, parent: str, child: str, xyz: tuple[float, float, float],
           rpy: tuple[float, float, float] = (0.0, 0.0, 0.0),
           axis: tuple[float, float, float] | None = None,
           limit: tuple[float, float, float, float] | None = None) -> str:
    s = (f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>'
         f'<child link="{child}"/>\n    <origin xyz="{_xyz(xyz)}" rpy="{_xyz(rpy)}"/>\n')
    if axis is not None:
        s += f'    <axis xyz="{_xyz(axis)}"/>\n'
    if limit is not None:
        lo, hi, effort, vel = limit
        s += (f'    <limit lower="{_f(lo)}" upper="{_f(hi)}" effort="{_f(effort)}" '
              f'velocity="{_f(vel)}"/>\n')
    return s + "  </joint>\n"


def _materials() -> str:
    return ('  <material name="ur_grey"><color rgba="0.70 0.72 0.75 1"/></material>\n'
            '  <material name="ur_blue"><color rgba="0.30 0.55 0.80 1"/></material>\n'
            '  <material name="steel"><color rgba="0.55 0.57 0.60 1"/></material>\n'
            '  <material name="palm"><color rgba="0.25 0.35 0.45 1"/></material>\n')


def ur5e_body() -> str:
    """Links and joints of the UR5e (``base_link`` .. ``tool0``)."""
    s = _cylinder_link("base_link", UR5E_MASS["base_link"], UR5E_RADIUS["base_link"],
                       (0, 0, 0), (0, 0, 0.09), "ur_grey")
    segments = {  # in each link's own frame (the frame after its joint's rotation)
        "shoulder_link": ((0, 0, 0.09), (0, 0, 0.1625 + 0.06)),
        "upper_arm_link": ((0, 0, 0), (-0.425, 0, 0)),
        "forearm_link": ((0, 0, 0), (-0.3922, 0, 0)),
        "wrist_1_link": ((0, 0, 0), (0, 0, 0.1333)),
        "wrist_2_link": ((0, 0, 0), (0, 0, 0.0997)),
        "wrist_3_link": ((0, 0, 0), (0, 0, 0.0996)),
    }
    parent, origin = "base_link", ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    for (jname, d, a, alpha), link, effort, limit in zip(UR5E_DH, UR5E_LINKS, UR5E_EFFORT,
                                                         UR5E_LIMIT, strict=True):
        start, end = segments[link]
        material = "ur_blue" if link in ("shoulder_link", "wrist_1_link", "wrist_3_link") \
            else "ur_grey"
        s += _cylinder_link(link, UR5E_MASS[link], UR5E_RADIUS[link], start, end, material)
        s += _joint(jname, "revolute", parent, link, origin[0], origin[1], (0, 0, 1),
                    (-limit, limit, effort, UR5E_VELOCITY))
        # Tz(d) Tx(a) Rx(alpha) carries this joint's frame into the next joint's frame
        parent, origin = link, ((a, 0.0, d), (alpha, 0.0, 0.0))
    tiny = _box_inertial(0.001, (0.01, 0.01, 0.01), (0, 0, 0))
    s += f'  <link name="tool0">\n{tiny}  </link>\n'
    s += _joint("wrist_3_link-tool0_fixed_joint", "fixed", parent, "tool0", origin[0],
                origin[1])
    return s


def gripper_body(mount: str | None) -> str:
    """Links and joints of the four-pin gripper; ``mount`` is the flange link it is fixed to."""
    g = config.load("gripper")
    sim = config.load("sim")["gripper"]
    (q_lo, q_hi), (r_lo, r_hi) = g["ranges"]["q"], g["ranges"]["r"]
    p_hi = max(g["ranges"]["p1"][1], g["ranges"]["p2"][1])
    x_max = max(abs(r_lo), abs(r_hi)) / 2 + p_hi / 2  # farthest pin from the palm centre
    pin_r, pin_l = float(g["pin_radius"]), float(g["pin_length"])
    housing = float(sim["housing_height"])
    effort_q, speed_q = float(g["max_effort"]), float(g["max_speed"])
    effort_x, speed_x = float(sim["spread_max_force"]), float(sim["spread_speed"])
    pin_mass = 7850.0 * math.pi * pin_r**2 * pin_l  # steel

    body_size = (0.14, 0.07, housing - 0.012)
    body_c = (0.0, 0.0, body_size[2] / 2)
    box = f'<box size="{_xyz(body_size)}"/>'
    s = ('  <link name="gripper_base">\n' + _box_inertial(0.9, body_size, body_c)
         + _geometry("visual", box, body_c, (0, 0, 0), "ur_grey")
         + _geometry("collision", box, body_c, (0, 0, 0)) + "  </link>\n")
    if mount is not None:
        s += _joint("tool0-gripper_base_fixed_joint", "fixed", mount, "gripper_base", (0, 0, 0))
    tiny = _box_inertial(0.001, (0.01, 0.01, 0.01), (0, 0, 0))
    s += f'  <link name="gripper_frame">\n{tiny}  </link>\n'
    s += _joint("gripper_frame_fixed_joint", "fixed", "gripper_base", "gripper_frame",
                (0, 0, housing))
    s += f'  <link name="camera_link">\n{tiny}  </link>\n'
    s += _joint("camera_fixed_joint", "fixed", "gripper_frame", "camera_link", (0, 0, 0))

    palm_size = (0.10, 0.004, 0.008)  # visual only: palms never touch the object
    palm_c = (0.0, 0.0, -0.006)
    pin_shape = f'<cylinder radius="{_f(pin_r)}" length="{_f(pin_l)}"/>'
    pin_c = (0.0, 0.0, pin_l / 2)
    for palm, sign, pins in ((1, 1.0, (1, 2)), (2, -1.0, (3, 4))):
        s += (f'  <link name="palm{palm}_link">\n'
              + _box_inertial(0.05, palm_size, palm_c)
              + _geometry("visual", f'<box size="{_xyz(palm_size)}"/>', palm_c, (0, 0, 0),
                          "palm") + "  </link>\n")
        s += _joint(f"palm{palm}_q_joint", "prismatic", "gripper_frame", f"palm{palm}_link",
                    (0, 0, 0), axis=(0, sign, 0),
                    limit=(q_lo / 2, q_hi / 2, effort_q, speed_q))
        for pin in pins:
            s += (f'  <link name="pin{pin}_link">\n'
                  + _cylinder_inertial(pin_mass, pin_r, pin_l, pin_c, (0, 0, 0))
                  + _geometry("visual", pin_shape, pin_c, (0, 0, 0), "steel")
                  + _geometry("collision", pin_shape, pin_c, (0, 0, 0)) + "  </link>\n")
            s += _joint(f"pin{pin}_joint", "prismatic", f"palm{palm}_link", f"pin{pin}_link",
                        (0, 0, 0), axis=(1, 0, 0), limit=(-x_max, x_max, effort_x, speed_x))
    return s


def robot(name: str, body: str) -> str:
    """Wrap links and joints into a URDF document."""
    return (f'<?xml version="1.0"?>\n<!-- generated by urdf/generate.py: do not edit -->\n'
            f'<robot name="{name}">\n{_materials()}{body}</robot>\n')


def documents() -> dict[str, str]:
    """Return ``{file name: URDF text}`` for the three descriptions."""
    return {
        "ur5e.urdf": robot("ur5e", ur5e_body()),
        "fourpin_gripper.urdf": robot("fourpin_gripper", gripper_body(None)),
        "ur5e_fourpin.urdf": robot("ur5e_fourpin", ur5e_body() + gripper_body("tool0")),
    }


def main() -> None:
    """Write the URDFs next to this script."""
    for fname, text in documents().items():
        (HERE / fname).write_text(text)
        print(f"wrote {HERE / fname}")


if __name__ == "__main__":
    main()

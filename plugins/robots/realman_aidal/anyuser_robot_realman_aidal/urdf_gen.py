"""Write the project's Realman AIDAL URDF from public kinematic facts, with primitive geometry.

RM65-B arm: joint origins/rpy/axes/limits from RealManRobot/rm_models
``RM65/urdf/RM65-B/urdf/RM65-B.urdf`` (Apache-2.0, commit bdb12ca3), velocity limits from
Realman's data (the URDF carries a placeholder), as gathered in
tests/data/realman_rm65b_joints.json. Platform: differential base ≈ 0.64 × 0.45 m,
drive wheels 0.296 m apart, r ≈ 0.085 m; prismatic lift (800 mm travel, paper); two arms on
the lift platform 0.20 m apart, tilted 45° outward; 2-DoF head with a D435 (community
``aidal_description`` package, Apache-2.0, and Realman's Warehouse_handling_robot README).

The base moves on dummy planar joints (``base_x``, ``base_y``, ``base_yaw``) driven from
integrated (v, ω); the wheels are cosmetic (fixed).

    python -m anyuser_robot_realman_aidal.urdf_gen   # rewrites urdf/aidal.urdf
"""

from __future__ import annotations

import math
from pathlib import Path

# RM65-B: name, origin xyz, origin rpy, lower/upper deg, velocity deg/s (all axes z)
RM65B = [
    ("joint_1", (0, 0, 0.2405), (0, 0, 0), 178, 180),
    ("joint_2", (0, 0, 0), (1.5708, -1.5708, 0), 130, 180),
    ("joint_3", (0.256, 0, 0), (0, 0, 1.5708), 135, 225),
    ("joint_4", (0, -0.21, 0), (1.5708, 0, 0), 178, 225),
    ("joint_5", (0, 0, 0), (-1.5708, 0, 0), 128, 225),
    ("joint_6", (0, -0.144, 0), (1.5708, 0, 0), 360, 225),
]
WHEEL_R_M = 0.085
WHEEL_SEP_M = 0.296
BASE_SIZE = (0.64, 0.45, 0.215)  # longitudinal x, lateral y, height
LIFT_TRAVEL_M = 0.80
LIFT_LOW_Z_M = 0.69  # platform height above the floor at the bottom of its travel
LIFT_VEL_MPS = 0.15
ARM_MOUNT = {"l": (0.11, 0.10, 0.03, -math.pi / 4), "r": (0.11, -0.10, 0.03, math.pi / 4)}
HEAD_CAMERA_XYZ = (0.10, 0.0, 0.23)  # on the lift platform, after pan/tilt
# Mop tool held in each gripper: a stick along the flange axis and a flat pad whose
# normal leans MOP_TILT_RAD from the stick, so the stick meets the floor at 45°.
GRIPPER_LEN_M = 0.10
MOP_STICK_LEN_M = 0.55
MOP_TILT_RAD = math.pi / 4
MOP_PAD_SIZE = (0.15, 0.22, 0.03)  # along the stroke, across it (tool width per pad), thick
URDF_PATH = Path(__file__).resolve().parent / "urdf" / "aidal.urdf"


def _inertial(m: float, s: float = 0.05) -> str:
    i = m * s * s / 6
    return (f'<inertial><mass value="{m}"/><inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" '
            f'izz="{i}"/></inertial>')


def _box_link(name: str, size, xyz, m: float, rgba: str, collide: bool = True) -> str:
    g = (f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}"/><geometry><box size="{size[0]} {size[1]} {size[2]}"/>'
         '</geometry>')
    col = f"<collision>{g}</collision>" if collide else ""
    return (f'  <link name="{name}">{_inertial(m)}<visual>{g}<material name="{name}_m">'
            f'<color rgba="{rgba}"/></material></visual>{col}</link>\n')


def _cyl_link(name: str, r: float, h: float, xyz, rpy, m: float, rgba: str) -> str:
    g = (f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
         f'<geometry><cylinder radius="{r}" length="{h}"/></geometry>')
    return (f'  <link name="{name}">{_inertial(m)}<visual>{g}<material name="{name}_m">'
            f'<color rgba="{rgba}"/></material></visual><collision>{g}</collision></link>\n')


def _joint(name: str, kind: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0), axis=None,
           lower=None, upper=None, vel=None, effort=100.0) -> str:
    s = (f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
         f'<origin xyz="{xyz[0]} {xyz[1]} {xyz[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>')
    if axis is not None:
        s += f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
    if lower is not None:
        s += f'<limit lower="{lower}" upper="{upper}" effort="{effort}" velocity="{vel}"/>'
    return s + "</joint>\n"


def rm65b(prefix: str, parent: str, xyz, rpy) -> str:
    """One RM65-B arm attached to ``parent``; links ``{prefix}link_0..6``, flange ``{prefix}flange``."""
    out = [_cyl_link(f"{prefix}link_0", 0.05, 0.2405, (0, 0, 0.12), (0, 0, 0), 1.0, "0.85 0.85 0.88 1"),
           _joint(f"{prefix}mount", "fixed", parent, f"{prefix}link_0", xyz, rpy)]
    # link bodies: a short cylinder at each joint frame, along the next offset
    bodies = [(0.045, 0.06), (0.045, 0.256), (0.04, 0.06), (0.04, 0.21), (0.035, 0.06), (0.035, 0.144)]
    for i, (name, oxyz, orpy, lim, vel) in enumerate(RM65B, start=1):
        r, _h = bodies[i - 1]
        out.append(_cyl_link(f"{prefix}link_{i}", r, 0.06, (0, 0, 0), (0, 0, 0), 0.8, "0.85 0.85 0.88 1"))
        out.append(_joint(f"{prefix}{name}", "revolute", f"{prefix}link_{i - 1}", f"{prefix}link_{i}",
                          oxyz, orpy, (0, 0, 1), round(-math.radians(lim), 6), round(math.radians(lim), 6),
                          round(math.radians(vel), 6), 60.0))
    out.append(f'  <link name="{prefix}flange"/>\n')
    out.append(_joint(f"{prefix}flange_joint", "fixed", f"{prefix}link_6", f"{prefix}flange"))
    return "".join(out)


def mop_tool(prefix: str) -> str:
    """Gripper, stick and pad on ``{prefix}flange``; frame ``{prefix}mop_head`` is the pad's
    bottom-face centre, x along the stroke (away from the stick), z the pad normal."""
    g, L = GRIPPER_LEN_M, MOP_STICK_LEN_M
    tx, ty, tz = MOP_PAD_SIZE
    end = g + L
    beta = -(math.pi - MOP_TILT_RAD)  # pad frame = flange frame rotated about y by beta
    nz = (math.sin(beta), 0.0, math.cos(beta))  # pad normal in the flange frame
    origin = (round(-tz * nz[0], 6), 0.0, round(end - tz * nz[2], 6))
    return "".join([
        _box_link(f"{prefix}gripper", (0.06, 0.09, g), (0, 0, g / 2), 0.6, "0.15 0.15 0.15 1"),
        _joint(f"{prefix}gripper_joint", "fixed", f"{prefix}flange", f"{prefix}gripper"),
        _cyl_link(f"{prefix}mop_stick", 0.012, L, (0, 0, g + L / 2), (0, 0, 0), 0.3, "0.75 0.6 0.2 1"),
        _joint(f"{prefix}mop_stick_joint", "fixed", f"{prefix}flange", f"{prefix}mop_stick"),
        _box_link(f"{prefix}mop_head", (tx, ty, tz), (0, 0, tz / 2), 0.4, "0.2 0.5 0.85 1"),
        _joint(f"{prefix}mop_head_joint", "fixed", f"{prefix}flange", f"{prefix}mop_head", origin,
               (0, round(beta, 6), 0)),
    ])


def build() -> str:
    _lx, _ly, lz = BASE_SIZE
    out = ['<?xml version="1.0"?>\n<!-- generated by anyuser_robot_realman_aidal.urdf_gen: do not edit -->\n'
           '<robot name="realman_aidal">\n', '  <link name="world_anchor"/>\n',
           '  <link name="base_x_link"/>\n', '  <link name="base_y_link"/>\n',
           _joint("base_x", "prismatic", "world_anchor", "base_x_link", axis=(1, 0, 0), lower=-100, upper=100,
                  vel=1.0, effort=1e4),
           _joint("base_y", "prismatic", "base_x_link", "base_y_link", axis=(0, 1, 0), lower=-100, upper=100,
                  vel=1.0, effort=1e4),
           _box_link("base_link", BASE_SIZE, (0, 0, 0.02 + lz / 2), 40.0, "0.2 0.2 0.22 1"),
           _joint("base_yaw", "revolute", "base_y_link", "base_link", axis=(0, 0, 1), lower=-1e4, upper=1e4,
                  vel=3.0, effort=1e4)]
    for side, y in (("left", WHEEL_SEP_M / 2), ("right", -WHEEL_SEP_M / 2)):
        out.append(_cyl_link(f"{side}_wheel", WHEEL_R_M, 0.04, (0, 0, 0), (math.pi / 2, 0, 0), 1.0,
                             "0.05 0.05 0.05 1").replace("<collision>", "<!-- cosmetic --><!--").replace(
                                 "</collision>", "-->"))
        out.append(_joint(f"{side}_wheel_joint", "fixed", "base_link", f"{side}_wheel", (0, y, WHEEL_R_M)))
    out.append(_box_link("column", (0.16, 0.30, 1.25), (0, 0, 0.625), 15.0, "0.9 0.9 0.9 1"))
    out.append(_joint("column_joint", "fixed", "base_link", "column", (-0.12, 0, 0.235)))
    out.append(_box_link("lift_platform", (0.14, 0.34, 0.06), (0, 0, 0), 4.0, "0.3 0.3 0.35 1"))
    out.append(_joint("lift", "prismatic", "base_link", "lift_platform", (0.02, 0, LIFT_LOW_Z_M),
                      axis=(0, 0, 1), lower=0.0, upper=LIFT_TRAVEL_M, vel=LIFT_VEL_MPS, effort=600.0))
    for p, (x, y, z, roll) in ARM_MOUNT.items():
        out.append(rm65b(f"{p}_", "lift_platform", (x, y, z), (roll, 0, 0)))
        out.append(mop_tool(f"{p}_"))
    out.append(_box_link("head_link", (0.05, 0.12, 0.05), (0, 0, 0), 0.5, "0.1 0.1 0.1 1"))
    out.append(_joint("head_pan", "revolute", "lift_platform", "head_link", (0.02, 0, 0.17), axis=(0, 0, 1),
                      lower=-1.256, upper=1.256, vel=2.0, effort=10.0))
    out.append('  <link name="head_camera"/>\n')
    out.append(_joint("head_camera_joint", "fixed", "head_link", "head_camera", (0.03, 0, 0.03)))
    out.append("</robot>\n")
    return "".join(out)


def main() -> None:
    URDF_PATH.write_text(build())
    print(URDF_PATH)


if __name__ == "__main__":
    main()

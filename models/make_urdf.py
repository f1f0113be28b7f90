#!/usr/bin/env python3
"""Generate the KUKA LWR IV URDFs of mpfc-drake from one parameter table.

Writes, next to this script:

* ``lwr4.urdf``         -- 7-DOF KUKA LWR IV (joints ``lwr_joint_1`` .. ``lwr_joint_7``).
* ``lwr4_planar.urdf``  -- the planar configuration of the thesis (Sec. 5.1.1): joints 1, 3,
  5, 6, 7 are ``fixed`` (held at 0), joints 2 and 4 actuated (2 DOF).

Run ``python models/make_urdf.py`` after editing the table; never edit the URDFs by hand.
Only the standard library is used.

Sources
-------
Inertial parameters (masses, COMs, inertia tensors about the COM, expressed in each link's
frame, full digits): kuka-isir/rtt_lwr, ``lwr_description/urdf/lwr.urdf.xacro``. SPEC.md names
commit da09857; that commit was not available to us, so the values are taken verbatim from
commit de7c1f5f8e604c63cda0b354ddbe44e436622a80, whose link 0..7 values all match SPEC.md's
rounded numbers (CAD-derived, uniform density). Later commits (e.g. 03efaf0) multiplied the
inertias of links 0, 1, 6 by 10 and of link 7 by 1000: those are NOT used.
The source's iyz signs of links 1, 2, 3, 5 look flipped against the meshes (SPEC.md); they are
kept as in the source. With joints 1, 3, 5, 6, 7 at 0 (planar model) every link rotates about
its own y axis only, so the planar dynamics use only iyy (plus masses and COMs); ixy/ixz/iyz
and the iyz sign question do not affect the planar model.

Kinematics: joint origins along z as in the source (0.102, 0.2085, 0.1915, 0.2085, 0.1915,
0.1985, 0.078), axes z, -y, z, +y, z, -y, z, with ONE deliberate change: the source puts joint
2's axis at 0.102 + 0.2085 = 0.3105 m above link 0, while the thesis's DH table (Table C.1)
has d1 = 0.31 m. We lower joint 1's origin to 0.1015 m so that joint 2's axis is at 0.31 m
(link 1's mass distribution relative to joint 2 is unchanged). Then joint 2 -> joint 4 is
0.1915 + 0.2085 = 0.40 m (DH d3), joint 4 -> joint 6 (wrist centre) is 0.1915 + 0.1985 =
0.39 m (DH d5), and joint 7's origin -- which is the flange, the origin of ``lwr_link_7`` -- is
0.078 m beyond joint 6 (DH 0.078). Joint 7 rotates about z, so where along z its frame sits does
not change the kinematics. The ``tool`` link is welded at the flange with zero offset, so with
all joints at 0 the tool tip is at 0.31 + 0.40 + 0.468 = 1.178 m above the base.

Joint limits (KUKA manuals, as collected in CentroEPiaggio/kuka-lwr, see SPEC.md 1): position
+-170, 120, 170, 120, 170, 120, 170 deg; effort 176, 176, 100, 100, 100, 38, 38 N m; velocity
110, 110, 128, 128, 204, 184, 184 deg/s. Angles are written in radians.

Geometry: simple primitives (cylinders, spheres) approximating the LWR's shape; collision
elements are named ``lwr_link_<i>_collision`` and ``tool_tip_collision`` (sphere of radius
5 mm at the origin of ``tool``).
"""

from __future__ import annotations

import math
from pathlib import Path

HERE = Path(__file__).resolve().parent

SOURCE = (
    "kuka-isir/rtt_lwr lwr_description/urdf/lwr.urdf.xacro "
    "@ de7c1f5f8e604c63cda0b354ddbe44e436622a80 (values match SPEC's da09857 rounding)"
)

# --------------------------------------------------------------------------------------------
# One source of truth.
# Links: mass [kg], COM [m] in link frame, inertia about COM in link frame
# (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2], verbatim from the source.
LINKS = [
    dict(mass=1.21032454350876,
         com=(-0.000638499331014356, 5.02538509694617e-06, 0.0482289968116927),
         inertia=(0.00262560565710656, 0.00280724642508563, 0.00306998250407766,
                  -5.2754950052563e-07, 3.77940202490646e-05, -2.56972470148208e-07)),
    dict(mass=2.30339938771869,
         com=(-6.33965437334127e-08, 0.0233273473346096, 0.118146290406178),
         inertia=(0.0156081163626041, 0.0153467542173805, 0.00440736079943446,
                  5.97319920503909e-08, -1.64780770629425e-07, 0.00319168949093809)),
    dict(mass=2.30343543179071,
         com=(1.26774962153076e-06, -0.032746486541291, 0.0736556727355962),
         inertia=(0.0142348526057094, 0.0141319978448755, 0.00424792208583136,
                  -3.73763310100809e-08, 1.70703603169075e-07, 0.00228090337255746)),
    dict(mass=2.30342143971329,
         com=(-1.40921289121243e-06, -0.0233297626126898, 0.11815047247629),
         inertia=(0.0156098024078732, 0.0153476851366831, 0.0044071430916942,
                  4.75479645197283e-08, 1.17852233217589e-07, -0.00319215869825882)),
    dict(mass=2.30343586527606,
         com=(1.12239473548659e-07, 0.0327442387470235, 0.073658815701594),
         inertia=(0.0142336552604204, 0.0141315528954361, 0.00424816761410708,
                  -5.89296043886227e-08, -1.568273589226e-07, -0.00228056254422505)),
    dict(mass=1.60059828363332,
         com=(-6.00824789920296e-07, 0.0207751869661564, 0.0862053948486382),
         inertia=(0.00880806620496216, 0.00813520145401624, 0.00359712267754715,
                  1.22820321842462e-07, -5.66844221164893e-08, 0.00261443543508601)),
    dict(mass=1.49302436988808,
         com=(-2.64519244286276e-08, -0.00451753627467652, -0.00295324741635017),
         inertia=(0.00298541138330797, 0.00299834927882566, 0.00323627047307316,
                  -3.97658663154265e-09, -1.71667243685877e-09, -2.53647350791604e-05)),
    dict(mass=0.108688241139613,
         com=(2.77555756156289e-17, 1.11022302462516e-16, -0.015814675599801),
         inertia=(4.17908737998876e-05, 4.17908737998876e-05, 7.00756879151782e-05,
                  0.0, 0.0, 0.0)),
]

# Joints 1..7: origin z offset in parent link frame [m], axis, limits.
# Joint 1's offset is 0.1015 (source: 0.102) so that joint 2's axis is at DH d1 = 0.31 m.
JOINT_Z = (0.1015, 0.2085, 0.1915, 0.2085, 0.1915, 0.1985, 0.078)
JOINT_AXIS = ((0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1))
POS_LIMIT_DEG = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0)
EFFORT_LIMIT = (176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0)
VEL_LIMIT_DEG = (110.0, 110.0, 128.0, 128.0, 204.0, 184.0, 184.0)

# Tool link at the flange (origin of lwr_link_7), zero offset; massless-ish.
TOOL_MASS = 1e-3
TOOL_TIP_RADIUS = 0.005
TOOL_INERTIA = 0.4 * TOOL_MASS * TOOL_TIP_RADIUS**2  # solid sphere, about each axis

# Primitive geometry per link (link frame): list of (kind, dims, xyz).
# Cylinders span the segment to the next joint, shortened by 5 mm at each end so that
# non-adjacent links never touch at q = 0 (adjacent bodies are filtered by Drake anyway).
ARM_RADIUS = 0.065
WRIST_RADIUS = 0.06


def _segment(length: float, radius: float) -> tuple:
    return ("cylinder", (radius, length - 0.01), (0.0, 0.0, length / 2))


GEOMETRY = [
    [_segment(JOINT_Z[0], 0.07)],  # link 0: base
    [_segment(JOINT_Z[1], ARM_RADIUS)],  # link 1: joint 1 -> joint 2
    [_segment(JOINT_Z[2], ARM_RADIUS)],  # link 2: joint 2 -> joint 3
    [_segment(JOINT_Z[3], ARM_RADIUS)],  # link 3: joint 3 -> joint 4
    [_segment(JOINT_Z[4], WRIST_RADIUS)],  # link 4: joint 4 -> joint 5
    [_segment(JOINT_Z[5], WRIST_RADIUS)],  # link 5: joint 5 -> joint 6
    [("sphere", (WRIST_RADIUS,), (0.0, 0.0, 0.0))],  # link 6: wrist around joint 6
    [("cylinder", (0.04, 0.02), (0.0, 0.0, -0.01))],  # link 7: flange disk below the flange
]

PLANAR_ACTUATED = (2, 4)  # joints kept revolute in lwr4_planar.urdf
COLORS = ("0.9 0.5 0.1 1", "0.8 0.8 0.8 1")


# --------------------------------------------------------------------------------------------
def check_inertia(name: str, mass: float, inertia: tuple) -> None:
    """Fail unless the inertia tensor is physically valid (PD, triangle inequality)."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    if not mass > 0:
        raise ValueError(f"{name}: mass must be positive, got {mass}")
    # Positive definiteness: Sylvester's criterion on the leading principal minors.
    m1 = ixx
    m2 = ixx * iyy - ixy * ixy
    m3 = (
        ixx * (iyy * izz - iyz * iyz)
        - ixy * (ixy * izz - iyz * ixz)
        + ixz * (ixy * iyz - iyy * ixz)
    )
    if not (m1 > 0 and m2 > 0 and m3 > 0):
        raise ValueError(f"{name}: inertia not positive definite (minors {m1}, {m2}, {m3})")
    # Triangle inequality on the principal moments (eigenvalues of the symmetric 3x3).
    lam = _eig_sym3(ixx, iyy, izz, ixy, ixz, iyz)
    tol = 1e-12 * max(lam)
    a, b, c = lam
    if not (a + b >= c - tol and b + c >= a - tol and a + c >= b - tol):
        raise ValueError(f"{name}: principal moments {lam} violate the triangle inequality")
    # ... and on the diagonal (implied by the above, checked for clarity).
    if not (ixx + iyy >= izz - tol and iyy + izz >= ixx - tol and ixx + izz >= iyy - tol):
        raise ValueError(f"{name}: diagonal moments violate the triangle inequality")


def _eig_sym3(a11, a22, a33, a12, a13, a23):
    """Eigenvalues of a symmetric 3x3 matrix (closed form, ascending)."""
    p1 = a12 * a12 + a13 * a13 + a23 * a23
    q = (a11 + a22 + a33) / 3.0
    if p1 == 0.0:
        return sorted((a11, a22, a33))
    p2 = (a11 - q) ** 2 + (a22 - q) ** 2 + (a33 - q) ** 2 + 2.0 * p1
    p = math.sqrt(p2 / 6.0)
    b11, b22, b33 = (a11 - q) / p, (a22 - q) / p, (a33 - q) / p
    b12, b13, b23 = a12 / p, a13 / p, a23 / p
    det_b = (
        b11 * (b22 * b33 - b23 * b23)
        - b12 * (b12 * b33 - b23 * b13)
        + b13 * (b12 * b23 - b22 * b13)
    )
    r = max(-1.0, min(1.0, det_b / 2.0))
    phi = math.acos(r) / 3.0
    e1 = q + 2.0 * p * math.cos(phi)
    e3 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    e2 = 3.0 * q - e1 - e3
    return sorted((e1, e2, e3))


def _f(x: float) -> str:
    return repr(float(x))


def _xyz(v) -> str:
    return " ".join(_f(x) for x in v)


def _geometry_xml(kind: str, dims: tuple) -> str:
    if kind == "cylinder":
        return f'<cylinder radius="{_f(dims[0])}" length="{_f(dims[1])}"/>'
    if kind == "sphere":
        return f'<sphere radius="{_f(dims[0])}"/>'
    raise ValueError(kind)


def _link_xml(name: str, mass: float, com, inertia, shapes, color: str) -> list[str]:
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    out = [
        f'  <link name="{name}">',
        "    <inertial>",
        f'      <origin xyz="{_xyz(com)}" rpy="0 0 0"/>',
        f'      <mass value="{_f(mass)}"/>',
        f'      <inertia ixx="{_f(ixx)}" ixy="{_f(ixy)}" ixz="{_f(ixz)}"'
        f' iyy="{_f(iyy)}" iyz="{_f(iyz)}" izz="{_f(izz)}"/>',
        "    </inertial>",
    ]
    for k, (kind, dims, xyz) in enumerate(shapes):
        suffix = "" if k == 0 else f"_{k}"
        geom = _geometry_xml(kind, dims)
        out += [
            f'    <visual name="{name}_visual{suffix}">',
            f'      <origin xyz="{_xyz(xyz)}" rpy="0 0 0"/>',
            f"      <geometry>{geom}</geometry>",
            f'      <material name="{name}_material"><color rgba="{color}"/></material>',
            "    </visual>",
            f'    <collision name="{name}_collision{suffix}">',
            f'      <origin xyz="{_xyz(xyz)}" rpy="0 0 0"/>',
            f"      <geometry>{geom}</geometry>",
            "    </collision>",
        ]
    out.append("  </link>")
    return out


def build_urdf(planar: bool) -> str:
    for i, link in enumerate(LINKS):
        check_inertia(f"lwr_link_{i}", link["mass"], link["inertia"])
    check_inertia("tool", TOOL_MASS, (TOOL_INERTIA,) * 3 + (0.0,) * 3)

    robot = "lwr4_planar" if planar else "lwr4"
    lines = [
        '<?xml version="1.0"?>',
        "<!-- GENERATED by models/make_urdf.py: do not edit by hand. -->",
        f"<!-- Inertials: {SOURCE}. -->",
        "<!-- Joint 1 origin 0.1015 (source 0.102) so joint 2's axis is at DH d1 = 0.31 m. -->",
    ]
    if planar:
        lines.append(
            "<!-- Planar configuration (thesis Sec. 5.1.1): joints 1, 3, 5, 6, 7 fixed at 0; "
            "joints 2 and 4 actuated. -->"
        )
    lines.append(f'<robot name="{robot}">')

    for i, link in enumerate(LINKS):
        lines += _link_xml(
            f"lwr_link_{i}",
            link["mass"],
            link["com"],
            link["inertia"],
            GEOMETRY[i],
            COLORS[i % 2],
        )

    actuated = []
    for j in range(1, 8):
        name = f"lwr_joint_{j}"
        fixed = planar and j not in PLANAR_ACTUATED
        lines.append(f'  <joint name="{name}" type="{"fixed" if fixed else "revolute"}">')
        lines.append(f'    <parent link="lwr_link_{j - 1}"/>')
        lines.append(f'    <child link="lwr_link_{j}"/>')
        lines.append(f'    <origin xyz="0 0 {_f(JOINT_Z[j - 1])}" rpy="0 0 0"/>')
        if not fixed:
            lim = math.radians(POS_LIMIT_DEG[j - 1])
            vel = math.radians(VEL_LIMIT_DEG[j - 1])
            lines.append(f'    <axis xyz="{" ".join(str(a) for a in JOINT_AXIS[j - 1])}"/>')
            lines.append(
                f'    <limit lower="{_f(-lim)}" upper="{_f(lim)}"'
                f' effort="{_f(EFFORT_LIMIT[j - 1])}" velocity="{_f(vel)}"/>'
            )
            actuated.append(name)
        lines.append("  </joint>")

    # Tool link welded at the flange (origin of lwr_link_7), zero offset.
    ti = _f(TOOL_INERTIA)
    r = _f(TOOL_TIP_RADIUS)
    lines += [
        '  <link name="tool">',
        "    <inertial>",
        '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'      <mass value="{_f(TOOL_MASS)}"/>',
        f'      <inertia ixx="{ti}" ixy="0.0" ixz="0.0" iyy="{ti}" iyz="0.0" izz="{ti}"/>',
        "    </inertial>",
        '    <visual name="tool_tip_visual">',
        '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'      <geometry><sphere radius="{r}"/></geometry>',
        '      <material name="tool_material"><color rgba="0.1 0.1 0.1 1"/></material>',
        "    </visual>",
        '    <collision name="tool_tip_collision">',
        '      <origin xyz="0 0 0" rpy="0 0 0"/>',
        f'      <geometry><sphere radius="{r}"/></geometry>',
        "    </collision>",
        "  </link>",
        '  <joint name="tool_joint" type="fixed">',
        '    <parent link="lwr_link_7"/>',
        '    <child link="tool"/>',
        '    <origin xyz="0 0 0" rpy="0 0 0"/>',
        "  </joint>",
    ]

    for name in actuated:
        lines += [
            f'  <transmission name="{name}_transmission">',
            "    <type>transmission_interface/SimpleTransmission</type>",
            f'    <joint name="{name}">',
            "      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>",
            "    </joint>",
            f'    <actuator name="{name}_motor">',
            "      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>",
            "      <mechanicalReduction>1</mechanicalReduction>",
            "    </actuator>",
            "  </transmission>",
        ]
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def main() -> None:
    for fname, planar in (("lwr4.urdf", False), ("lwr4_planar.urdf", True)):
        path = HERE / fname
        path.write_text(build_urdf(planar))
        print(f"wrote {path}")


if __name__ == "__main__":
    main()

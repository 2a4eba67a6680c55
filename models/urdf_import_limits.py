"""The bounds of :func:`models.urdf_import.import_urdf` and its joint-name patterns.

Declared here, without NumPy or Pinocchio, so that ``ctbc model import --help`` (which states
them) loads neither; :mod:`models.urdf_import` reads them from here.
"""

from __future__ import annotations

from models.names import JointKind

#: Right-leg joint origins must mirror the left's to this [m].
MIRROR_TOLERANCE = 1e-6
#: Joint axes in the base frame must be along x or y to this (sine of the angle) [-].
AXIS_TOLERANCE = 1e-6
#: A stated wheel radius may differ from the collision cylinder's by this [m].
WHEEL_RADIUS_TOLERANCE = 1e-3
#: The wheel cylinder's centre may sit this far off the wheel axis, and the wheel's centre of
#: mass this far from the wheel centre (the spec puts it there) [m].
WHEEL_CENTRE_TOLERANCE = 1e-3
#: A wheel cylinder axis may be this far (sine of the angle) from the wheel joint axis [-].
WHEEL_CYLINDER_AXIS_TOLERANCE = 1e-3
#: Largest relative mass difference between a left link and its right mirror [-]. The spec's
#: mean keeps the total mass and the fore-aft and vertical centre of mass exactly; what it moves
#: (the lateral centre of mass) the URDF check bounds (:data:`COM_TOLERANCE`). CAD exports of
#: one robot differ by a few per cent (4 % in a public hobby biped's thighs).
MAX_MASS_ASYMMETRY = 0.10
#: Largest inertia error of a body: ``||I - I_spec||_2 / lambda_max(I)`` in base axes [-].
MAX_INERTIA_ERROR = 0.5
#: Largest relative change of a collision group's volume (base, leg links, wheel) [-].
MAX_VOLUME_CHANGE = 1.0
#: Agreement of the spec with the URDF: wheel centres and joint anchors [m], total mass
#: (relative), centre of mass at the default pose [m].
FK_TOLERANCE = 1e-6
MASS_TOLERANCE = 1e-9
COM_TOLERANCE = 1e-3

#: Name fragments of each joint kind, tried in this order on the joint's name (lower case).
NAME_PATTERNS: dict[JointKind, tuple[str, ...]] = {
    "abad": ("abad", "abduct", "hip_roll", "hiproll", "haa", "roll"),
    "hip": ("hip_pitch", "hippitch", "hfe", "thigh", "hip"),
    "knee": ("knee", "kfe", "shank", "calf", "tibia"),
    "wheel": ("wheel", "foot", "tire", "tyre"),
}

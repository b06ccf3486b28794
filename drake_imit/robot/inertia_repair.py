"""Physically impossible link inertias, repaired on load and reported.

A rigid body's rotational inertia about its centre of mass has principal moments
``I_1, I_2, I_3`` that are those of some mass distribution exactly when its
principal second moments of mass are not negative::

    S_k = (I_i + I_j - I_k) / 2 >= 0     ({i, j, k} = {1, 2, 3})

(``S_k`` is the integral of ``x_k^2 dm`` along the k-th principal axis; the condition
is the triangle inequality of the moments, and it implies they are >= 0). Exported
URDFs break it: Romeo's right shoulder-yaw and elbow-yaw links carry moments
whose triangle inequality fails by a factor of 5 (0.00066 + 0.00068 < 0.0066 kg m^2);
the iCub's, tested the same way, hold it (its legs and head are point masses,
:data:`ROUND_OFF_KG_M2`). Drake takes such a model as given, and a
simulation of it is not one of a body that could exist.

The repair: in the principal axes, every negative ``S_k`` is raised to 0 and the
moments are rebuilt as ``I_k = S_i + S_j``; the axes, the mass and the centre of
mass are kept. Among inertias with the same axes, that is the nearest valid one
in second-moment coordinates, and it leaves a valid inertia unchanged, bit for bit
(the element is not touched). Each repaired link is reported in one line (the
scenario's ``warnings``, and ``drake-imit kinematics``), never silently.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
ROUND_OFF_KG_M2 = 1e-12
ROUND_OFF_RELATIVE = 1e-9
"""A second moment of mass above -(1e-12 kg m^2 + 1e-9 * trace) is round-off, not an
error: the iCub's legs and head are point masses whose exported moments (1e-20 kg m^2)
fall below zero by that much. Drake accepts them, and a weld holds them."""
INERTIA_ENTRIES = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
"""The matrix entry of each of :data:`INERTIA_KEYS`."""


def _matrix(element: ET.Element) -> np.ndarray:
    """The (3, 3) inertia matrix of a URDF ``<inertia>`` element, kg m^2."""
    v = {k: float(element.get(k, "0")) for k in INERTIA_KEYS}
    return np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )


def repaired_inertia(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The nearest valid inertia with the same principal axes (module docstring).

    Parameters
    ----------
    inertia : array, shape (3, 3)
        Symmetric rotational inertia about the centre of mass, kg m^2.

    Returns
    -------
    (array (3, 3), array (3,), array (3,)) or None
        The repaired inertia, the principal moments before and after (kg m^2);
        None when ``inertia`` is valid already.
    """
    moments, axes = np.linalg.eigh(0.5 * (inertia + inertia.T))
    second = 0.5 * (moments.sum() - 2.0 * moments)  # S_k = (I_i + I_j - I_k) / 2
    if np.all(second >= -(ROUND_OFF_KG_M2 + ROUND_OFF_RELATIVE * moments.sum())):
        return None
    second = np.maximum(second, 0.0)
    fixed = second.sum() - second  # I_k = S_i + S_j
    return (axes * fixed) @ axes.T, moments, fixed


def repair_inertias(root: ET.Element) -> list[str]:
    """Repair every physically impossible ``<inertia>`` of a URDF tree in place.

    Parameters
    ----------
    root : Element
        The ``<robot>`` element.

    Returns
    -------
    list of str
        One line per repaired link: its name and principal moments before and after.
    """
    lines = []
    for link in root.findall("link"):
        element = link.find("inertial/inertia")
        if element is None:
            continue
        repair = repaired_inertia(_matrix(element))
        if repair is None:
            continue
        fixed, before, after = repair
        for key, (i, j) in zip(INERTIA_KEYS, INERTIA_ENTRIES, strict=True):
            element.set(key, f"{fixed[i, j]:.12g}")
        lines.append(
            f"link {link.get('name')!r}: principal moments "
            f"{', '.join(f'{v:.3g}' for v in before)} kg m^2 are no body's (a second moment "
            f"of mass < 0); repaired to {', '.join(f'{v:.3g}' for v in after)}"
        )
    return lines

"""Model files: where they are, and the URDF text Drake parses for a robot description.

A model is named by a file in the packaged ``models/`` folder, a path, or a
``package://<package>/<path>`` URI of an installed description package (e.g.
``example-robot-data``, the ``robots`` extra; also any package on
``ROS_PACKAGE_PATH``). :func:`prepared_urdf` turns a whole humanoid into what
the experiment needs, without editing the file:

- every joint outside the two arms becomes a fixed joint at its held angle
  (0 unless the description says otherwise), with its transmissions removed,
  so the plant's positions are exactly the arms' joints;
- links outside the arms and outside ``clearance_bodies`` lose their collision
  geometry (legs and head never meet the table or the moving arm);
- collision meshes Drake cannot read (STL, COLLADA) become their convex hull,
  written once as an OBJ file in the user's cache folder and declared convex
  (Drake's distance queries need convex shapes);
- pairs of links the description names as overlapping by construction get a
  Drake collision filter group, so no plant checks them;
- visual meshes Meshcat cannot show (STL) become OBJ copies, cached beside the hulls;
- relative mesh paths become absolute (the text is parsed from a string);
- link inertias that no body could have are repaired and reported
  (:mod:`~drake_imit.robot.inertia_repair`).
"""

from __future__ import annotations

import hashlib
import os
import sysconfig
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import PackageMap

from drake_imit.io.scenario import model_file, packaged_models_folder
from drake_imit.robot.inertia_repair import repair_inertias
from drake_imit.util.atomic_io import write_text
from drake_imit.util.errors import InputError, ModelError
from drake_imit.util.input_limits import (
    MAX_MESH_BYTES,
    MAX_MODEL_BYTES,
    check_regular,
    read_regular,
)

PACKAGE_NAME = "drake_imit_models"
"""The ROS package name of ``models/package.xml`` (``package://drake_imit_models/...``)."""

DRAKE_NAMESPACE = "http://drake.mit.edu"
ET.register_namespace("drake", DRAKE_NAMESPACE)
CONVEX_MESH_SUFFIXES = (".obj", ".vtk", ".gltf")
"""Mesh files Drake computes convex hulls of itself."""

HULL_DIRECTIONS = 400
"""A mesh's hull is cut down to its extreme vertices in this many directions spread over
the sphere: the table rows take the lowest of them at every knot, and the minimum-distance
constraint queries them. Measured on the G1's and Romeo's meshes (5000 test directions),
the surface moves inwards by at most 1.3 mm on the arm links and 2.6 mm (G1) / 3.7 mm
(Romeo) on the torsos, against 2.8 / 6.1 mm at 200 directions and 0.6 / 1.4 mm at 800;
800 took the G1's experiment from 54 s to 95 s (more vertices in every distance query)."""


def models_dir() -> Path:
    """The folder of the packaged model files (``drake_imit.models``)."""
    return packaged_models_folder()


def _installed_package_xmls() -> list[Path]:
    """``package.xml`` files of description packages installed in this environment
    (pip wheels built with cmeel, such as example-robot-data, put them under
    ``cmeel.prefix/share``)."""
    share = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share"
    return sorted(share.glob("*/package.xml")) if share.is_dir() else []


def package_map() -> PackageMap:
    """Drake's package map: the packaged models, installed description packages and
    ``ROS_PACKAGE_PATH``."""
    packages = PackageMap.MakeEmpty()
    packages.AddPackageXml(str(models_dir() / "package.xml"))
    for xml in _installed_package_xmls():
        packages.AddPackageXml(str(xml))
        if not packages.Contains(xml.parent.name):  # example-robot-data's URIs use its folder
            packages.Add(xml.parent.name, str(xml.parent))
    if os.environ.get("ROS_PACKAGE_PATH"):
        packages.PopulateFromRosPackagePath()
    return packages


def resolve_model(model: str | Path, field: str = "model") -> Path:
    """Resolve a model name to a file.

    Parameters
    ----------
    model : str or Path
        A bare file name (``"hoap2_arms.urdf"``) is looked up in the packaged
        models folder first; ``package://<package>/<path>`` in the installed
        packages; anything else is a path, relative to the working directory.
    field : str
        The scenario field, for messages.

    Raises
    ------
    ModelError
        The file or the package does not exist (one line naming the field).
    """
    text = str(model)
    if text.startswith("package://"):
        path = _package_file(text, package_map(), f"{field} = {text!r}")
        if not path.is_file():
            raise ModelError(f"{field} = {text!r}: no such file in its package")
        return path
    path = model_file(model)
    if path is None:
        also = f" (nor in {models_dir()})" if Path(model).name == text else ""
        raise ModelError(f"{field} = {text!r}: model file not found{also}")
    return path


def check_scenario_models(scenario: Any) -> None:
    """The model files of a scenario's ``[robot]`` and ``[demonstrator]`` exist.

    The loader checks a file name or a path; a ``package://`` URI needs the package
    map, so it is resolved here, before any work.

    Raises
    ------
    ModelError
        Naming the scenario file, the field (``robot.model``) and the value.
    """
    for field in ("robot", "demonstrator"):
        try:
            resolve_model(getattr(scenario, field).model, f"{field}.model")
        except ModelError as exc:
            raise ModelError(f"{scenario.source}: {exc}") from None


def model_files_digest(models: tuple[str, ...]) -> str:
    """SHA-256 (hex) of the model files ``models`` name (scenario ``model`` values) and of
    every mesh file each URDF names: what a result computed on them depends on, so a
    resumed run notices any change to them.

    Raises
    ------
    ModelError
        A model or mesh file that is missing or not a regular file.
    """
    digest = hashlib.sha256()
    for model in models:
        path = resolve_model(model)
        data = _read_model_file(path, kind="model file", limit=MAX_MODEL_BYTES)
        digest.update(hashlib.sha256(data).digest())
        try:
            meshes = [m.get("filename") for m in ET.fromstring(data).iter("mesh")]
        except ET.ParseError:
            continue  # not a URDF (Drake reads it): the file itself is hashed
        for filename in dict.fromkeys(m for m in meshes if m):
            mesh = _mesh_path(filename, path.parent, package_map())
            blob = _read_model_file(mesh, kind="mesh", limit=MAX_MESH_BYTES)
            digest.update(hashlib.sha256(blob).digest())
    return digest.hexdigest()


# -- the prepared URDF -------------------------------------------------------------------


def _cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "drake-imit"


def convex_hull_obj(mesh_file: Path) -> Path:
    """The convex hull of a mesh file (STL, COLLADA, ...), cut to its extreme vertices in
    :data:`HULL_DIRECTIONS` directions, as an OBJ file (made once, with trimesh)."""

    def hull_obj(trimesh, mesh) -> str:
        hull = mesh.convex_hull
        extreme = np.unique(np.argmax(hull.vertices @ sphere_directions(HULL_DIRECTIONS).T, 0))
        hull = trimesh.convex.convex_hull(hull.vertices[extreme])
        lines = [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in hull.vertices]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in hull.faces]
        return "\n".join(lines) + "\n"

    return _cached_obj(mesh_file, f"hulls/directions={HULL_DIRECTIONS}", hull_obj)


VISUAL_MESH_SUFFIXES = (".obj", ".gltf", ".dae")
"""Mesh files Drake's Meshcat shows (the replay); others become OBJ copies."""


def visual_obj(mesh_file: Path) -> Path:
    """A mesh file Meshcat cannot show (STL) as an OBJ file (made once, with trimesh)."""
    return _cached_obj(mesh_file, "meshes", lambda _, mesh: mesh.export(file_type="obj"))


def _cached_obj(mesh_file: Path, kind: str, make: Callable[[Any, Any], str]) -> Path:
    """``make(trimesh, mesh) -> OBJ text`` of a mesh file, written once into the user's cache
    folder (``<kind>`` without its ``=...`` tag), keyed by the file's content and ``kind``."""
    data = _read_model_file(mesh_file, kind="mesh", limit=MAX_MESH_BYTES)
    up = collada_up_axis(mesh_file, data)
    tag = kind if up == "Z_UP" else f"{kind}/{up}"
    key = hashlib.sha256(data + tag.encode()).hexdigest()[:24]
    target = _cache_dir() / kind.split("/")[0] / f"{key}.obj"
    if not _verified_entry(target):
        trimesh = _trimesh(mesh_file)
        try:
            mesh = trimesh.load(str(mesh_file), force="mesh")
            if up == "Y_UP":  # the file's y is up; the link frame's z is
                mesh.apply_transform(Y_UP_TO_Z_UP)
            text = make(trimesh, mesh)
        except Exception as error:  # trimesh raises many types on a bad file
            raise ModelError(f"{mesh_file}: unreadable mesh: {error}") from None
        body = text.encode()
        write_text(target, text + f"{CACHE_SEAL}{hashlib.sha256(body).hexdigest()}\n")
    return target


Y_UP_TO_Z_UP = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
"""The rotation (+90 deg about x) that takes a COLLADA file's Y_UP axes to Z_UP ones."""


def collada_up_axis(mesh_file: Path, data: bytes) -> str:
    """The ``<up_axis>`` of a COLLADA file ("Z_UP" for any other mesh, and by default).

    COLLADA puts its vertices in axes with this one up; a viewer turns them so that
    it is the model's z. trimesh reads the vertices as they stand, so a Y_UP mesh
    (the iCub's) would lie turned 90 deg about x in its link: :func:`_cached_obj`
    turns it. X_UP is refused (no shipped model has it).

    Raises
    ------
    ModelError
        An X_UP file, naming it.
    """
    if mesh_file.suffix.lower() != ".dae":
        return "Z_UP"
    head = data[:4096].decode("utf-8", errors="replace")
    start = head.find("<up_axis>")
    if start < 0:
        return "Z_UP"  # as trimesh reads it (COLLADA says Y_UP; no shipped mesh omits it)
    up = head[start + len("<up_axis>") :].split("<", 1)[0].strip()
    if up not in ("Y_UP", "Z_UP"):
        raise ModelError(f"{mesh_file}: COLLADA up_axis {up!r}: expected Y_UP or Z_UP")
    return up


CACHE_SEAL = "# drake-imit sha256 "
"""The last line of a cached OBJ: the SHA-256 of the lines above it (an OBJ comment)."""


def _verified_entry(entry: Path) -> bool:
    """Whether the cache file ``entry`` is one this module wrote whole: a regular file
    whose last line seals the rest. Anything else (truncated, edited, a FIFO, a folder,
    a link elsewhere) is written again."""
    try:
        if entry.is_symlink():
            return False
        blob = read_regular(entry, kind="cached mesh", limit=MAX_MESH_BYTES)
    except InputError:
        return False
    body, _, seal = blob.rstrip(b"\n").rpartition(b"\n")
    expected = (CACHE_SEAL + hashlib.sha256(body + b"\n").hexdigest()).encode()
    return seal == expected


def _read_model_file(path: Path, *, kind: str, limit: int) -> bytes:
    """The bytes of a model or mesh file (a regular file, at most ``limit`` bytes), as a
    ModelError naming it."""
    try:
        return read_regular(path, kind=kind, limit=limit)
    except InputError as error:
        raise ModelError(str(error)) from None


def check_model_file(path: Path) -> None:
    """Refuse (ModelError) a model file that is not a regular file, before Drake opens it."""
    try:
        check_regular(path, kind="model file")
    except InputError as error:
        raise ModelError(str(error)) from None


def _check_mesh(path: Path) -> Path:
    """``path``, a mesh file Drake will read itself: refused unless a regular file."""
    try:
        check_regular(path, kind="mesh")
    except InputError as error:
        raise ModelError(str(error)) from None
    return path


def _trimesh(mesh_file: Path):
    try:
        import trimesh
    except ImportError:
        raise ModelError(
            f"{mesh_file}: a {mesh_file.suffix} mesh needs trimesh (pip install '.[robots]')"
        ) from None
    return trimesh


def sphere_directions(n: int) -> np.ndarray:
    """``n`` unit vectors (n, 3) spread evenly over the sphere (a Fibonacci lattice)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (3.0 - np.sqrt(5.0)) * k
    r = np.sqrt(1.0 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def _package_file(uri: str, packages: PackageMap, where: str) -> Path:
    """The file a ``package://<package>/<path>`` URI names (it may not exist)."""
    name, _, rest = uri[len("package://") :].partition("/")
    if not packages.Contains(name):
        raise ModelError(
            f"{where}: package {name!r} is not installed (example-robot-data: pip install "
            "'.[robots]')"
        )
    return Path(packages.GetPath(name)) / rest


def _mesh_path(filename: str, base: Path, packages: PackageMap) -> Path:
    if filename.startswith("package://"):
        return _package_file(filename, packages, f"{base}: mesh {filename!r}")
    if filename.startswith("file://"):
        return Path(filename[len("file://") :])
    return base / filename


def _children(root: ET.Element, path: Path) -> dict[str, list[str]]:
    """The child links of each link (from the joints), checked to form a tree: no link the
    child of two joints, no cycle (else a ModelError naming the file and the joint)."""
    children: dict[str, list[str]] = {}
    parent_of: dict[str, str] = {}
    for joint in root.iter("joint"):
        p, c = joint.find("parent"), joint.find("child")
        if p is not None and c is not None:
            parent, child = p.get("link"), c.get("link")
            if child in parent_of or child == parent:
                raise ModelError(
                    f"{path}: joint {joint.get('name')!r}: link {child!r} already has a parent"
                    f" ({parent_of.get(child, child)!r}); a URDF's links form a tree"
                )
            parent_of[child] = parent
            children.setdefault(parent, []).append(child)
    for start in parent_of:  # one parent each: a cycle is a walk up that comes back
        seen, here = {start}, parent_of[start]
        while here in parent_of:
            if here in seen:
                raise ModelError(
                    f"{path}: the joints form a cycle through link {here!r}; a URDF's links "
                    "form a tree"
                )
            seen.add(here)
            here = parent_of[here]
    return children


def _below(link: str, children: dict[str, list[str]]) -> set[str]:
    out, todo = set(), [link]
    while todo:
        here = todo.pop()
        out.add(here)
        todo.extend(children.get(here, []))
    return out


def _weld(joint: ET.Element, angle: float) -> None:
    """Turn a joint into a fixed one at ``angle`` (rad) about its axis."""
    kind = joint.get("type")
    joint.set("type", "fixed")
    origin = joint.find("origin")
    if angle and kind in ("revolute", "continuous"):
        if origin is None:
            origin = ET.SubElement(joint, "origin")
        axis_el = joint.find("axis")
        axis = np.array(
            [float(v) for v in (axis_el.get("xyz") if axis_el is not None else "1 0 0").split()]
        )
        rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
        R = RotationMatrix(RollPitchYaw(rpy)).multiply(
            RotationMatrix(AngleAxis(angle, axis / np.linalg.norm(axis)))
        )
        origin.set("rpy", " ".join(f"{v:.12g}" for v in RollPitchYaw(R).vector()))
    elif angle and kind == "prismatic":
        raise ModelError(f"joint {joint.get('name')!r}: a prismatic joint can only be held at 0")
    for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
        for child in joint.findall(tag):
            joint.remove(child)


@dataclass(frozen=True)
class PreparedURDF:
    """A description's model as every plant of it parses it, and what preparing it repaired.

    Attributes
    ----------
    text : str
        The prepared URDF (module docstring).
    inertia_repairs : tuple of str
        One line per link inertia no body could have, and what it became
        (:mod:`~drake_imit.robot.inertia_repair`).
    """

    text: str
    inertia_repairs: tuple[str, ...]


def inertia_repairs(description: Any) -> tuple[str, ...]:
    """The lines reporting the link inertias preparing the model repaired (empty for a
    model used as its file stands); ``RobotDescription.prepared`` keeps them."""
    if description.is_packaged_layout:
        return ()
    return description.prepared.inertia_repairs


def prepare_urdf(description: Any) -> PreparedURDF:
    """The URDF of a ``description.RobotDescription``'s model, prepared as the module
    docstring says, with the inertias it repaired (``RobotDescription.prepared`` keeps it:
    every plant of one description parses the same text).

    Raises
    ------
    ModelError
        Not a URDF, a joint of the description missing, or an unreadable mesh
        (one line naming the file).
    """
    path = description.path
    try:
        root = ET.fromstring(_read_model_file(path, kind="model file", limit=MAX_MODEL_BYTES))
    except ET.ParseError as error:
        raise ModelError(f"{path}: malformed model file: {error}") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: a [robot.arms] description needs a URDF model")
    repairs = tuple(repair_inertias(root))
    joints = {j.get("name"): j for j in root.findall("joint")}
    arm_joints = [name for layout in description.arms for name in layout.joints]
    for arm, layout in zip(("left", "right"), description.arms, strict=True):
        for index, name in enumerate(layout.joints):
            if name not in joints:
                raise ModelError(
                    f"{description.field}.arms.{arm}[{index}].joint = {name!r}: "
                    f"no such joint in {path.name}"
                )
    children = _children(root, path)
    _check_arm_joints(path, description, joints)
    arm_links = set().union(
        *(_below(joints[a.joints[0]].find("child").get("link"), children) for a in description.arms)
    )
    _weld_the_rest(root, joints, set(arm_joints), dict(description.hold))
    keep = arm_links | set(description.clearance_bodies or ())
    links = {link.get("name") for link in root.findall("link")}
    for body in description.clearance_bodies or ():
        if body not in links:
            raise ModelError(
                f"{description.field}.arms.clearance_bodies: no link {body!r} in {path.name}"
            )
    packages = package_map()
    for link in root.findall("link"):
        for collision in link.findall("collision"):
            if link.get("name") not in keep:
                link.remove(collision)
                continue
            _convex_collision(collision, path.parent, packages)
        for visual in link.findall("visual"):
            mesh = visual.find("geometry/mesh")
            if mesh is not None:
                file = _mesh_path(mesh.get("filename"), path.parent, packages)
                if file.suffix.lower() not in VISUAL_MESH_SUFFIXES:
                    file = visual_obj(file)
                _check_mesh(file)
                mesh.set("filename", file.resolve().as_uri())
    _ignore_collisions(root, description, links)
    return PreparedURDF(ET.tostring(root, encoding="unicode"), repairs)


def _check_arm_joints(path: Path, description: Any, joints: dict[str, ET.Element]) -> None:
    """Each arm joint turns within finite limits: a continuous joint, or a limit that is
    missing or not a finite lower <= upper, is a ModelError naming the joint."""
    for arm, layout in zip(("left", "right"), description.arms, strict=True):
        for index, name in enumerate(layout.joints):
            joint = joints[name]
            limit = joint.find("limit")
            try:
                low, high = (float(limit.get(k, "nan")) for k in ("lower", "upper"))
            except (AttributeError, ValueError):
                low = high = float("nan")
            if joint.get("type") != "revolute" or not np.isfinite([low, high]).all() or low > high:
                raise ModelError(
                    f"{path}: {description.field}.arms.{arm}[{index}].joint = {name!r} is a "
                    f"{joint.get('type')} joint (limits {low} to {high}): expected a revolute "
                    "joint with finite limits"
                )


def _ignore_collisions(root: ET.Element, description: Any, links: set[str]) -> None:
    """One Drake collision filter group per ignored pair, ignoring itself."""
    for index, pair in enumerate(description.ignore_collisions):
        for link in pair:
            if link not in links:
                raise ModelError(
                    f"{description.field}.arms.ignore_collisions: no link {link!r} in "
                    f"{description.path.name}"
                )
        name = f"drake_imit_ignored_pair_{index}"
        group = ET.SubElement(root, f"{{{DRAKE_NAMESPACE}}}collision_filter_group", name=name)
        for link in pair:
            ET.SubElement(group, f"{{{DRAKE_NAMESPACE}}}member", link=link)
        ET.SubElement(group, f"{{{DRAKE_NAMESPACE}}}ignored_collision_filter_group", name=name)


def _weld_the_rest(
    root: ET.Element, joints: dict[str, ET.Element], arm_joints: set[str], hold: dict[str, float]
) -> None:
    for name in hold:
        if name not in joints or name in arm_joints:
            raise ModelError(f"arms.hold: {name!r} is not a joint outside the arms")
    welded = set()
    for name, joint in joints.items():
        if name in arm_joints or joint.get("type") == "fixed":
            continue
        if joint.find("parent").get("link") == "world":
            root.remove(joint)
            continue
        _weld(joint, hold.get(name, 0.0))
        welded.add(name)
    for transmission in root.findall("transmission"):
        used = {j.get("name") for j in transmission.iter("joint")}
        if used & welded:
            root.remove(transmission)
    for link in root.findall("link"):
        if link.get("name") == "world":
            root.remove(link)


def _convex_collision(collision: ET.Element, base: Path, packages: PackageMap) -> None:
    mesh = collision.find("geometry/mesh")
    if mesh is None:
        return
    file = _mesh_path(mesh.get("filename"), base, packages)
    if file.suffix.lower() not in CONVEX_MESH_SUFFIXES:
        file = convex_hull_obj(file)
    _check_mesh(file)
    mesh.set("filename", file.resolve().as_uri())
    if mesh.find(f"{{{DRAKE_NAMESPACE}}}declare_convex") is None:
        ET.SubElement(mesh, f"{{{DRAKE_NAMESPACE}}}declare_convex")

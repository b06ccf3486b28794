"""The demonstration folder format: ``write_demonstrations``, ``load_demonstrations``.

A demonstration set is a folder with one ``manifest.toml`` and two CSV files per
demonstration. The synthetic demonstrator writes it (``drake-imit demonstrate``)
and the experiment reads it back (``drake-imit experiment --demos DIR``), so real
recordings in this format can replace the synthetic ones.

``manifest.toml``::

    format = "drake-imit-demonstrations"
    format_version = 1
    scenario = "bekkering"          # optional: where the set came from
    seed = 7                        # optional
    dot_names = ["red", "green"]    # the dots of the set-up, in column order

    [units]                         # fixed: anything else is rejected
    time = "s"
    joint_angles = "deg"
    positions = "m"

    [rates]                         # nominal sample rates, Hz
    joints_hz = 100.0
    vision_hz = 15.0

    [noise]                         # optional: sensor accuracy, if known
    joint_deg = 1.5
    vision_m = 0.01
    missed_detection_probability = 0.0

    [[demonstrations]]              # one table per demonstration, in order
    id = 0
    arm = "right"                   # the demonstrator's arm: "left" | "right"
    gesture = "ipsilateral"         # "ipsilateral" | "contralateral"; omit if unknown
    dots_present = true
    joints_file = "000_joints.csv"
    vision_file = "000_vision.csv"

``NNN_joints.csv``: a header, then one row per joint sample; ``time_s`` starts at
0 and rises strictly, every step within 25 % of ``1 / joints_hz``; the angles are
anatomical (``docs/internals.md``), in **degrees**, and must all be finite::

    time_s,left_shoulder_flexion_deg,left_shoulder_abduction_deg,left_humeral_rotation_deg,
      left_elbow_flexion_deg,right_shoulder_flexion_deg,...,right_elbow_flexion_deg

``NNN_vision.csv``: one row per camera frame (step within 25 % of ``1 / vision_hz``),
positions in the world frame in **metres**; when ``dots_present`` the three
columns of each dot in ``dot_names`` follow, otherwise there are none::

    time_s,left_hand_x_m,left_hand_y_m,left_hand_z_m,right_hand_x_m,right_hand_y_m,
      right_hand_z_m,red_x_m,red_y_m,red_z_m,green_x_m,green_y_m,green_z_m

A missed detection is a point with three empty cells (``nan`` is read the same
way); a point with only some cells empty is an error.

Inside the package angles are radians. The writer stores each angle as the
shortest decimal (at most 20 significant digits) whose exact conversion back
(decimal arithmetic, then one rounding to float) gives the very same radian
value, and times and positions with ``repr`` precision, so write -> load is
bit-identical. Files are written atomically, the manifest last. Every load error
is one line ``<file>: <field or row/column> = <value>: expected ...``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from decimal import Context, Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drake_imit.encoding.demonstration import Demonstration
from drake_imit.io.scenario import ARMS, GESTURES
from drake_imit.robot.robot_model import ANATOMICAL_JOINTS
from drake_imit.util.errors import InputError
from drake_imit.util.input_limits import (
    MAX_ANGLE_DEG,
    MAX_CSV_BYTES,
    MAX_POSITION_M,
    MAX_RATE_HZ,
    MAX_VISION_START_S,
    MIN_RATE_HZ,
    read_regular,
)
from drake_imit.util.toml_input import read_toml, refuse_unknown_keys

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "MANIFEST",
    "UNITS",
    "joint_columns",
    "load_demonstrations",
    "vision_columns",
]


FORMAT = "drake-imit-demonstrations"


FORMAT_VERSION = 1


MANIFEST = "manifest.toml"


UNITS = {"time": "s", "joint_angles": "deg", "positions": "m"}


RATE_TOLERANCE = 0.25
"""A time step may differ from ``1 / rate`` by this fraction of it."""


MAX_FILE_BYTES = MAX_CSV_BYTES


ARM_REACH_BOUND_M = 1.0
"""No point of a human hand is farther than this (m) from any joint axis of its arm: a joint
turning by r rad moves the hand at most ``ARM_REACH_BOUND_M * r``."""


HAND_SLACK_M = 0.10
"""Hand travel (m) the arm's joints need not explain: the trunk's lean, camera noise."""


MIN_HAND_FRAMES = 4
"""Camera frames in which a demonstration's moving hand must be detected."""


JOINT_JUMP = (math.radians(45.0), 50.0)
"""A joint's step between two samples is refused (a spike, not a motion) when it is larger
than both this angle (rad) and this speed (rad/s) times the time step: the synthetic
sets' steps stay under 18 rad/s (mostly sensor noise at 100 Hz), a human reach under
about 15 rad/s; the angle keeps slow recordings' large steps."""


HAND_JUMP = (0.30, 5.0)
"""The same for the camera's hand points (m, m/s) between consecutive detections: a reaching
hand peaks near 1-2 m/s."""


_TOP_KEYS = {"format", "format_version", "scenario", "seed", "dot_names", "units", "rates", "noise"}


_RATE_KEYS = {"joints_hz", "vision_hz"}


_NOISE_KEYS = {"joint_deg", "vision_m", "missed_detection_probability"}


_DEMO_KEYS = {"id", "arm", "gesture", "dots_present", "joints_file", "vision_file"}


# Exact degree <-> radian conversion in decimal arithmetic (50 digits of pi).
_PI = Decimal("3.1415926535897932384626433832795028841971693993751")


_WIDE = Context(prec=50)


_RAD_PER_DEG = _WIDE.divide(_PI, Decimal(180))


_DEG_PER_RAD = _WIDE.divide(Decimal(180), _PI)


_DIGITS = (17, 18, 19, 20, 21)


def joint_columns() -> tuple[str, ...]:
    """Header of a joints file: ``time_s`` then 8 angle columns in degrees."""
    return ("time_s", *(f"{arm}_{name}_deg" for arm in ARMS for name in ANATOMICAL_JOINTS))


def vision_columns(dot_names: Iterable[str]) -> tuple[str, ...]:
    """Header of a vision file: ``time_s``, both hands, then each named dot (x, y, z, m)."""
    points = [f"{arm}_hand" for arm in ARMS] + list(dot_names)
    return ("time_s", *(f"{point}_{axis}_m" for point in points for axis in "xyz"))


def radians_from_degree_text(text: str) -> float:
    """Radians from a decimal degree string: exact product, one rounding to float."""
    return float(_WIDE.multiply(Decimal(text), _RAD_PER_DEG))


def degree_text(radians: float) -> str:
    """The shortest decimal degree string that :func:`radians_from_degree_text` maps
    back to exactly ``radians`` (float, finite)."""
    text = repr(math.degrees(radians))  # the short form; exact about 3 times in 4
    if radians_from_degree_text(text) == radians:
        return text
    exact = _WIDE.multiply(Decimal(radians), _DEG_PER_RAD)
    for digits in _DIGITS:
        rounded = Context(prec=digits).plus(exact).normalize()
        text = format(rounded, "f") if abs(rounded.adjusted()) < 6 else str(rounded)
        if radians_from_degree_text(text) == radians:
            return text
    raise ValueError(f"no exact degree text for {radians!r}")  # cannot happen: 21 digits suffice


def _float_text(value: float) -> str:
    return "" if math.isnan(value) else repr(float(value))


def _check_rate(
    time_s: NDArray, rate_hz: float, source: Any, field: str, *, first_row: int | None = None
) -> None:
    """Every time step within :data:`RATE_TOLERANCE` of ``1 / rate_hz``.

    ``first_row`` is the file row of sample 0 (errors then name the file row of
    the later sample of the bad step); None names the sample index instead.
    """
    steps = np.diff(time_s)
    nominal = 1.0 / rate_hz
    bad = np.flatnonzero(np.abs(steps - nominal) > RATE_TOLERANCE * nominal)
    if bad.size:
        i = int(bad[0]) + 1
        where = f"row {first_row + i}, {field} step" if first_row else f"{field}[{i}] step"
        raise InputError.at(
            source,
            where,
            float(steps[i - 1]),
            f"about 1/{rate_hz:g} Hz = {nominal:.6g} s (the rate in the manifest)",
        )


def _get(table: Mapping[str, Any], key: str, source: Path, field: str) -> Any:
    if key not in table:
        raise InputError(f"{source}: {field} is missing")
    return table[key]


def _rate(value: Any, source: Path, field: str) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, int | float)
        or not MIN_RATE_HZ <= value <= MAX_RATE_HZ
    ):
        raise InputError.at(
            source, field, value, f"a rate from {MIN_RATE_HZ:g} to {MAX_RATE_HZ:g} Hz"
        )
    return float(value)


def _file_name(value: Any, source: Path, field: str) -> str:
    if (
        not isinstance(value, str)
        or not value
        or Path(value).name != value
        or value in (".", "..")
        or not value.isprintable()  # a NUL cannot be in a file name, a newline should not
    ):
        raise InputError.at(source, field, value, "a file name inside the folder")
    return value


def _read_manifest(folder: Path) -> dict[str, Any]:
    source = folder / MANIFEST
    if folder.exists() and not folder.is_dir():
        raise InputError(
            f"{folder}: not a folder (a demonstration set is a folder holding {MANIFEST})"
        )
    if not folder.is_dir():
        raise InputError(f"{folder}: demonstration folder not found")
    data = read_toml(source, kind="manifest file")

    refuse_unknown_keys(data, _TOP_KEYS | {"demonstrations"}, source, "")
    if data.get("format") != FORMAT:
        raise InputError.at(source, "format", data.get("format"), repr(FORMAT))
    if data.get("format_version") != FORMAT_VERSION:
        raise InputError.at(source, "format_version", data.get("format_version"), "1")
    units = _get(data, "units", source, "units")
    if not isinstance(units, dict):
        raise InputError.at(source, "units", units, "a table")
    refuse_unknown_keys(units, set(UNITS), source, "units.")
    for key, unit in UNITS.items():
        value = _get(units, key, source, f"units.{key}")
        if value != unit:
            raise InputError.at(source, f"units.{key}", value, repr(unit))
    rates = _get(data, "rates", source, "rates")
    if not isinstance(rates, dict):
        raise InputError.at(source, "rates", rates, "a table")
    refuse_unknown_keys(rates, _RATE_KEYS, source, "rates.")
    for key in sorted(_RATE_KEYS):
        rates[key] = _rate(_get(rates, key, source, f"rates.{key}"), source, f"rates.{key}")
    noise = data.get("noise", {})
    if not isinstance(noise, dict):
        raise InputError.at(source, "noise", noise, "a table")
    refuse_unknown_keys(noise, _NOISE_KEYS, source, "noise.")
    for key, value in noise.items():
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not 0 <= value < math.inf
        ):
            raise InputError.at(source, f"noise.{key}", value, "a number >= 0")
    dot_names = _get(data, "dot_names", source, "dot_names")
    if (
        not isinstance(dot_names, list)
        or not all(isinstance(n, str) and n for n in dot_names)
        or len(set(dot_names)) != len(dot_names)
    ):
        raise InputError.at(source, "dot_names", dot_names, "a list of distinct dot names")
    entries = _get(data, "demonstrations", source, "demonstrations")
    if not isinstance(entries, list) or not entries:
        raise InputError.at(source, "demonstrations", entries, "one or more [[demonstrations]]")
    for index, entry in enumerate(entries):
        _check_entry(entry, index, source, bool(dot_names))
    return data


def _check_entry(entry: Any, index: int, source: Path, have_dots: bool) -> None:
    prefix = f"demonstrations[{index}]"
    if not isinstance(entry, dict):
        raise InputError.at(source, prefix, entry, "a table")
    refuse_unknown_keys(entry, _DEMO_KEYS, source, f"{prefix}.")
    if _get(entry, "id", source, f"{prefix}.id") != index or isinstance(entry["id"], bool):
        raise InputError.at(source, f"{prefix}.id", entry["id"], f"{index} (ids count from 0)")
    arm = _get(entry, "arm", source, f"{prefix}.arm")
    if arm not in ARMS:
        raise InputError.at(source, f"{prefix}.arm", arm, "'left' or 'right'")
    gesture = entry.get("gesture")
    if gesture is not None and gesture not in GESTURES:
        raise InputError.at(
            source, f"{prefix}.gesture", gesture, "'ipsilateral' or 'contralateral'"
        )
    dots = _get(entry, "dots_present", source, f"{prefix}.dots_present")
    if not isinstance(dots, bool):
        raise InputError.at(source, f"{prefix}.dots_present", dots, "true or false")
    if dots and not have_dots:
        raise InputError.at(source, f"{prefix}.dots_present", dots, "false (dot_names is empty)")
    for key in ("joints_file", "vision_file"):
        _file_name(_get(entry, key, source, f"{prefix}.{key}"), source, f"{prefix}.{key}")


def _read_rows(path: Path, columns: tuple[str, ...], why: str = "") -> list[list[str]]:
    """The data rows of a CSV file, each checked to have the header's columns (``why`` says,
    in a wrong header's message, what decides them)."""
    blob = read_regular(path, kind=f"CSV file (listed in {MANIFEST})", limit=MAX_FILE_BYTES)
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    lines = text.splitlines()
    if not lines:
        raise InputError.at(path, "header", "", ",".join(columns))
    header = [cell.strip() for cell in lines[0].split(",")]
    if len(header) != len(columns):
        raise InputError.at(
            path, "header", f"{len(header)} columns", f"{len(columns)} columns{why}"
        )
    for index, (got, want) in enumerate(zip(header, columns, strict=True)):
        if got != want:
            raise InputError.at(path, f"header column {index + 1}", got, repr(want))
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        cells = [cell.strip() for cell in line.split(",")]
        if len(cells) != len(columns):
            raise InputError.at(
                path, f"row {number}", f"{len(cells)} columns", f"{len(columns)} columns"
            )
        rows.append(cells)
    if len(rows) < 2:
        raise InputError.at(path, "rows", len(rows), "at least 2 samples")
    return rows


def _number(cell: str, path: Path, row: int, column: str) -> Decimal:
    try:
        return Decimal(cell)
    except InvalidOperation:
        raise InputError.at(path, f"row {row}, {column}", cell, "a number") from None


def _finite_float(
    value: Decimal, scale: Decimal | None, cell: str, where: tuple[Path, str], expected: str
) -> float:
    """``value`` (times ``scale``, exactly, one rounding) as a finite float, or an InputError.

    A finite decimal such as ``1e400`` overflows to an infinite float (or the
    exact product overflows the decimal context); both are rejected here.
    """
    try:
        number = float(value if scale is None else _WIDE.multiply(value, scale))
    except ArithmeticError:  # decimal.Overflow and friends
        number = math.inf
    if not math.isfinite(number):
        raise InputError.at(where[0], where[1], cell, expected)
    return number


def _times(rows: list[list[str]], path: Path, rate_hz: float, *, from_zero: bool) -> NDArray:
    times = np.empty(len(rows))
    for i, cells in enumerate(rows):
        where = (path, f"row {i + 2}, time_s")
        value = _number(cells[0], path, i + 2, "time_s")
        if not value.is_finite():
            raise InputError.at(*where, cells[0], "a finite time in s")
        times[i] = _finite_float(value, None, cells[0], where, "a finite time in s")
    if from_zero and times[0] != 0.0:
        raise InputError.at(path, "row 2, time_s", rows[0][0], "0 (joint samples start at 0 s)")
    if not 0.0 <= times[0] <= MAX_VISION_START_S:
        raise InputError.at(
            path,
            "row 2, time_s",
            rows[0][0],
            f"a first frame from 0 to {MAX_VISION_START_S:g} s (the joints' clock starts at 0)",
        )
    steps = np.diff(times)
    bad = np.flatnonzero(steps <= 0.0)
    if bad.size:
        i = int(bad[0]) + 1
        kind = "duplicated" if steps[i - 1] == 0.0 else "decreasing"
        raise InputError.at(
            path, f"row {i + 2}, time_s", rows[i][0], f"a time after {rows[i - 1][0]} ({kind})"
        )
    _check_rate(times, rate_hz, path, "time_s", first_row=2)
    return times


def _read_joints(path: Path, rate_hz: float) -> tuple[NDArray, NDArray]:
    columns = joint_columns()
    rows = _read_rows(path, columns)
    times = _times(rows, path, rate_hz, from_zero=True)
    angles = np.empty((len(rows), 8))
    for i, cells in enumerate(rows):
        for j, cell in enumerate(cells[1:]):
            where = (path, f"row {i + 2}, {columns[j + 1]}")
            value = _number(cell, path, i + 2, columns[j + 1]) if cell else Decimal("nan")
            if not value.is_finite():
                raise InputError.at(*where, cell, "a finite angle in degrees")
            angles[i, j] = _finite_float(
                value, _RAD_PER_DEG, cell, where, "a finite angle in degrees"
            )
            if abs(angles[i, j]) > math.radians(MAX_ANGLE_DEG):
                raise InputError.at(*where, cell, f"a finite angle within +-{MAX_ANGLE_DEG:g} deg")
    return times, angles.reshape(len(rows), 2, 4)


def _read_vision(
    path: Path, rate_hz: float, dot_names: tuple[str, ...]
) -> tuple[NDArray, NDArray, NDArray]:
    columns = vision_columns(dot_names)
    dots = f"the dots {list(dot_names)}" if dot_names else "no dots"
    rows = _read_rows(path, columns, f" (both hands and {dots}: its entry's dots_present)")
    times = _times(rows, path, rate_hz, from_zero=False)
    values = np.empty((len(rows), len(columns) - 1))
    for i, cells in enumerate(rows):
        for j, cell in enumerate(cells[1:]):
            if not cell or cell.lower() == "nan":
                values[i, j] = np.nan
                continue
            where = (path, f"row {i + 2}, {columns[j + 1]}")
            value = _number(cell, path, i + 2, columns[j + 1])
            if not value.is_finite():
                raise InputError.at(*where, cell, "a finite m")
            values[i, j] = _finite_float(value, None, cell, where, "a finite m")
            if abs(values[i, j]) > MAX_POSITION_M:
                raise InputError.at(*where, cell, f"a finite m within +-{MAX_POSITION_M:g}")
    points = values.reshape(len(rows), -1, 3)
    partial = np.isnan(points).any(axis=2) & ~np.isnan(points).all(axis=2)
    if partial.any():
        i, k = (int(v) for v in np.argwhere(partial)[0])
        column = columns[1 + 3 * k][: -len("_x_m")]
        raise InputError.at(
            path, f"row {i + 2}, {column}", rows[i][1 + 3 * k : 4 + 3 * k], "3 values or 3 empty"
        )
    return times, points[:, :2], points[:, 2:]


def _check_steps(
    times: NDArray, values: NDArray, names: Sequence[str], path: Path, jump: tuple, unit: str
) -> None:
    """Refuse a step between consecutive finite samples of ``values`` (n, k) larger than
    both ``jump[0]`` and ``jump[1]`` per second (``JOINT_JUMP``, ``HAND_JUMP``); rows are
    counted as in the file (the header is row 1), ``names`` name the k columns."""
    for j, name in enumerate(names):
        seen = np.flatnonzero(np.isfinite(values[:, j]))
        if len(seen) < 2:
            continue
        step = np.abs(np.diff(values[seen, j]))
        bound = np.maximum(jump[0], jump[1] * np.diff(times[seen]))
        bad = np.flatnonzero(step > bound)
        if len(bad):
            row, before = int(seen[bad[0] + 1]), int(seen[bad[0]])
            scale = math.degrees(1.0) if unit == "deg" else 1.0
            raise InputError.at(
                path,
                f"row {row + 2}, {name}",
                f"{scale * values[row, j]:.4g} {unit} after {scale * values[before, j]:.4g} "
                f"{unit} at row {before + 2}",
                f"a step of at most {scale * jump[0]:g} {unit} or {jump[1]:g} "
                f"{'rad' if unit == 'deg' else unit}/s between samples (a spike?)",
            )


def _check_recorded_motion(
    index: int, entry: Mapping[str, Any], root: Path, joints: tuple, vision: tuple
) -> None:
    """Refuse one demonstration's files where they cannot be its motion: spikes in either
    file, a joints record much shorter than the camera's, an ``arm`` label naming the arm
    that does not move, joints that travel too little for the hand (radians)."""
    (joint_t, angles), (vision_t, hands) = joints, vision
    joints_path, vision_path = root / entry["joints_file"], root / entry["vision_file"]
    _check_steps(
        joint_t, angles.reshape(len(angles), 8), joint_columns()[1:], joints_path, JOINT_JUMP, "deg"
    )
    _check_steps(
        vision_t, hands.reshape(len(hands), 6), vision_columns(())[1:], vision_path, HAND_JUMP, "m"
    )
    joint_span, vision_span = joint_t[-1] - joint_t[0], vision_t[-1] - vision_t[0]
    if joint_span < vision_span - 2.0 * float(np.max(np.diff(vision_t), initial=0.0)):
        raise InputError.at(
            joints_path,
            "time_s",
            f"{joint_span:.3g} s of samples",
            f"about the {vision_span:.3g} s that {entry['vision_file']} covers",
        )
    arm = ARMS.index(entry["arm"])
    seen = int(np.sum(np.all(np.isfinite(hands[:, arm]), axis=1)))
    if seen < MIN_HAND_FRAMES:
        raise InputError.at(
            vision_path,
            f"{entry['arm']}_hand_* columns",
            f"{seen} frames with the hand seen",
            f"at least {MIN_HAND_FRAMES} (the encoding follows the moving hand's path)",
        )
    travel = np.sum(np.ptp(angles, axis=0), axis=1)  # per arm, rad
    if travel[arm] < travel[1 - arm]:
        raise InputError.at(
            root / MANIFEST,
            f"demonstrations[{index}].arm",
            entry["arm"],
            f"{ARMS[1 - arm]!r}: in {entry['joints_file']} the {entry['arm']} arm's joints "
            f"travel {math.degrees(travel[arm]):.0f} deg, the {ARMS[1 - arm]} arm's "
            f"{math.degrees(travel[1 - arm]):.0f} deg; the labelled arm is the one that moves",
        )
    _check_joint_travel(angles, hands, entry, root)


def _check_files_named_once(entries: Sequence[Mapping[str, Any]], root: Path) -> None:
    """Refuse a manifest in which two demonstrations (or both files of one) name one file."""
    named: dict[str, str] = {}
    for index, entry in enumerate(entries):
        for key in ("joints_file", "vision_file"):
            field = f"demonstrations[{index}].{key}"
            name = entry[key]  # a plain file name (``_file_name``)
            if name in named:
                raise InputError.at(
                    root / MANIFEST,
                    field,
                    entry[key],
                    f"a file no other entry names ({named[name]} does)",
                )
            named[name] = field


def _check_joint_travel(
    angles: NDArray, hands: NDArray, entry: Mapping[str, Any], root: Path
) -> None:
    """Refuse joint angles too small for the hand's travel (radians in the ``_deg`` columns).

    The hand cannot move farther from its first seen point than ``ARM_REACH_BOUND_M``
    times the summed ranges of its arm's four joints, plus ``HAND_SLACK_M``. On the
    synthetic sets the joints travel at least 2.3 rad for at most 0.52 m of hand
    travel; angles in radians read as degrees travel 57 times less.
    """
    arm = ARMS.index(entry["arm"])
    q = angles[:, arm]
    travel_rad = float(np.sum(q.max(axis=0) - q.min(axis=0)))
    seen = hands[:, arm][~np.isnan(hands[:, arm]).any(axis=1)]
    if len(seen) < 2:
        return
    hand_m = float(np.max(np.linalg.norm(seen - seen[0], axis=1)))
    if hand_m <= ARM_REACH_BOUND_M * travel_rad + HAND_SLACK_M:
        return
    need_deg = math.degrees((hand_m - HAND_SLACK_M) / ARM_REACH_BOUND_M)
    raise InputError.at(
        root / entry["joints_file"],
        f"{entry['arm']}_*_deg columns",
        f"{math.degrees(travel_rad):.2f} deg of travel",
        f"at least {need_deg:.0f} deg for the hand's {100 * hand_m:.0f} cm in "
        f"{entry['vision_file']} (angles in radians?)",
    )


def load_demonstrations(folder: str | Path) -> tuple[Demonstration, ...]:
    """Read a demonstration set written by :func:`write_demonstrations` (or by hand).

    Parameters
    ----------
    folder : str or Path
        The folder holding ``manifest.toml`` and the CSV files.

    Returns
    -------
    tuple of Demonstration
        In manifest order; angles converted to radians.

    Raises
    ------
    InputError
        One line naming the file, the field (or row and column) and the value:
        a missing folder, manifest or listed file; unknown manifest keys; wrong
        units; an arm that is not left/right; a wrong header or column count;
        a non-numeric cell; NaN joint angles; time stamps that repeat, go back
        or disagree with the manifest's rate; a partly missing point; a file named
        twice; a spike (``JOINT_JUMP``, ``HAND_JUMP``); a joints record much shorter
        than the camera's; an ``arm`` whose joints move less than the other arm's;
        joint angles that travel too little for the hand's path (radians written as
        degrees, :func:`_check_joint_travel`).
    """
    root = Path(folder)
    manifest = _read_manifest(root)
    rates = manifest["rates"]
    all_dots = tuple(manifest["dot_names"])
    _check_files_named_once(manifest["demonstrations"], root)
    demos = []
    for index, entry in enumerate(manifest["demonstrations"]):
        dots = all_dots if entry["dots_present"] else ()
        joint_t, angles = _read_joints(root / entry["joints_file"], rates["joints_hz"])
        vision_t, hands, dot_points = _read_vision(
            root / entry["vision_file"], rates["vision_hz"], dots
        )
        _check_recorded_motion(index, entry, root, (joint_t, angles), (vision_t, hands))
        demos.append(
            Demonstration(
                arm=entry["arm"],
                gesture=entry.get("gesture"),
                dots_present=entry["dots_present"],
                joint_time_s=joint_t,
                joint_angles=angles,
                vision_time_s=vision_t,
                hand_positions=hands,
                dot_positions=dot_points,
                dot_names=dots,
            )
        )
    return tuple(demos)

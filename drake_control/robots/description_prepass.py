"""The pre-pass over the user's URDF or SDF file, and Drake's parse of its result.

`prepare_description` reads the file with the line of every element, leaves
out its collision geometry and the mimic couplings of locked joints, makes
mesh paths absolute and scales masses, and mends what Drake refuses though
other parsers take it: a material defined twice, ``drake:`` names without
their namespace, a transmission of a joint the file does not have, a mimic
on a fixed joint. `add_description` parses the result with Drake from its
text, and Drake's errors and warnings then name the user's file and its own
lines. The mends and Drake's warnings go to the ``drake_control`` logger once
per file and process: each mend and a summary of the warnings as WARNING
lines, every warning as an INFO line.
"""

import bisect
import dataclasses
import logging
import re
import threading
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path
from xml.parsers import expat

from pydrake.multibody.parsing import Parser
from pydrake.multibody.tree import ModelInstanceIndex

from drake_control.errors import InputError

LOGGER = logging.getLogger("drake_control")
"""Where the mends and Drake's warnings are reported."""

DRAKE_NAMESPACE = "http://drake.mit.edu"

_MIMICS = ("mimic", "drake:mimic")


@dataclasses.dataclass(frozen=True)
class LineMap:
    """The user's line of each line of the text Drake parses: that of the
    element that starts at or before it."""

    text_lines: tuple[int, ...]
    """The line in the text where each element starts, in document order."""

    file_lines: tuple[int, ...]
    """The line in the user's file where the same element starts."""

    def __call__(self, line: int) -> int:
        k = bisect.bisect_right(self.text_lines, line) - 1
        return self.file_lines[max(k, 0)]


@dataclasses.dataclass(frozen=True)
class Description:
    """The text Drake parses in place of the user's file, and what it took."""

    path: str
    """The user's file, as given."""

    text: str
    kind: str
    """'urdf' or 'sdf'."""

    efforts: dict[str, float]
    """The effort limit of each joint the file states."""

    mends: tuple[str, ...]
    """One line for each kind of mend the pre-pass made."""

    lines: LineMap

    def located(self, message: str) -> tuple[str, str]:
        """Splits a message of Drake's into where in the user's file
        ("PATH:LINE", or "PATH") and what (one line)."""
        line, text = _DRAKE_LOCATION.match(message).groups()
        where = f"{self.path}:{self.lines(int(line))}" if line else self.path
        return where, " ".join(text.split())


_DRAKE_LOCATION = re.compile(
    r"(?:<(?:literal|data)-string>(?:\.\w+)?(?::(\d+))?: )?(?:(?:error|warning): )?(.*)", re.S
)
"""Drake's "<literal-string>.urdf:LINE: warning: WHAT" (or "<data-string>:LINE"
from SDFormat), any part but WHAT missing; it matches every message."""


def prepare_description(file: Path, path: str, mass_scale: float, locked: set[str]) -> Description:
    """The pre-pass over the user's file `file` (named `path` in messages):
    without collision geometry and the mimic couplings of `locked` joints,
    with relative mesh paths made absolute, masses times `mass_scale` and
    the mends Drake needs. Raises InputError, one line naming the file and
    line, for what cannot be mended."""
    root, lines = _read(file, path)
    mends = [_declare_drake_namespace(root, lines, path)]
    if root.tag == "robot":  # URDF
        mends += _mend_materials(root, lines, path)
    mends += [
        _drop_transmissions_of_missing_joints(root, lines, path),
        _drop_mimics(root, lines, path, locked),
    ]
    efforts = _efforts(root, path)
    for parent in root.iter():
        for child in [c for c in parent if c.tag == "collision"]:
            parent.remove(child)
        if "filename" in parent.attrib:  # URDF meshes
            parent.attrib["filename"] = _absolute(parent.attrib["filename"], file)
        if parent.tag == "uri" and parent.text:  # SDF meshes and includes
            parent.text = _absolute(parent.text.strip(), file)
    for inertial in root.iter("inertial"):
        _scale_inertial(inertial, mass_scale)
    text = ET.tostring(root, encoding="unicode")
    kept = tuple(lines[element] for element in root.iter())
    return Description(
        path=path,
        text=text,
        kind=file.suffix.lower()[1:],
        efforts=efforts,
        mends=tuple(mend for mend in mends if mend),
        lines=LineMap(_start_lines(text), kept),
    )


def _read(file: Path, path: str) -> tuple[ET.Element, dict[ET.Element, int]]:
    """The file's element tree and the line where each element starts.

    Names stay as written (``drake:joint``, ``xmlns:drake``), as Drake reads
    them: no namespace processing, so no prefix is refused as unbound."""
    builder = ET.TreeBuilder()
    parser = expat.ParserCreate()
    parser.buffer_text = True
    lines = {}

    def start(tag, attributes):
        lines[builder.start(tag, attributes)] = parser.CurrentLineNumber

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.CharacterDataHandler = builder.data
    try:
        parser.Parse(file.read_bytes(), True)
    except expat.ExpatError as error:
        raise InputError(
            f"{path}:{error.lineno}: not valid XML ({expat.ErrorString(error.code)} at column "
            f"{error.offset + 1}); fix the file there"
        ) from error
    return builder.close(), lines


def _start_lines(text: str) -> tuple[int, ...]:
    """The line where each element of `text` starts, in document order."""
    parser = expat.ParserCreate()
    lines = []
    parser.StartElementHandler = lambda tag, attributes: lines.append(parser.CurrentLineNumber)
    parser.Parse(text, True)
    return tuple(lines)


def _listed(items: list[tuple[str, int]]) -> str:
    """ "'a' (line 3), 'b' (lines 5, 9)": names with the lines they are at."""
    at: dict[str, list[int]] = {}
    for name, line in items:
        at.setdefault(name, []).append(line)
    return ", ".join(
        f"{name!r} (line{'s' if len(ls) > 1 else ''} {', '.join(map(str, ls))})"
        for name, ls in at.items()
    )


def _them(items: list) -> str:
    return "them" if len(items) > 1 else "it"


def _declare_drake_namespace(root: ET.Element, lines, path: str) -> str:
    """Declares ``xmlns:drake`` on the root if the file uses ``drake:`` names
    without it (Drake reads them either way; other XML tools refuse them)."""
    if any(key == "xmlns:drake" for element in root.iter() for key in element.attrib):
        return ""
    used = next(
        (e for e in root.iter() if any(n.startswith("drake:") for n in (e.tag, *e.attrib))),
        None,
    )
    if used is None:
        return ""
    root.set("xmlns:drake", DRAKE_NAMESPACE)
    return (
        f"{path}:{lines[used]}: the file uses drake: names without declaring their namespace; "
        f'declared xmlns:drake="{DRAKE_NAMESPACE}" (XML tools other than Drake refuse the file '
        f"without it)"
    )


def _material_content(material: ET.Element):
    """What a URDF material defines (its color and texture), None for a
    reference by name."""
    color, texture = material.find("color"), material.find("texture")
    if color is None and texture is None:
        return None
    rgba = color.get("rgba", "").split() if color is not None else None
    try:
        rgba = tuple(float(value) for value in rgba) if rgba is not None else None
    except ValueError:
        pass  # compared as written
    return rgba, texture.get("filename") if texture is not None else None


def _mend_materials(root: ET.Element, lines, path: str) -> list[str]:
    """Drake takes one definition per material name. A top-level material
    repeated with the same content: the repeat is dropped; with other
    content: InputError. A visual's own definition with other content than
    the first: the visual keeps its color under a name of its own."""
    top = [child for child in root if child.tag == "material"]
    inline = [m for visual in root.iter("visual") for m in visual if m.tag == "material"]
    names = {material.get("name") for material in top + inline}
    first: dict[str, tuple[object, int]] = {}
    repeats, recolored = [], []
    for material in top + inline:
        content, name, line = _material_content(material), material.get("name"), lines[material]
        if content is None:
            continue
        if name not in first:
            first[name] = content, line
            continue
        first_content, first_line = first[name]
        if material in top and content != first_content:
            raise InputError(
                f"{path}:{line}: material {name!r} is defined again with other content than at "
                f"line {first_line}; Drake takes one definition per name: rename one of them "
                f"(and the visuals that use it) or remove one"
            )
        if material in top:
            root.remove(material)
            repeats.append((name, line))
        elif content != first_content:
            own = f"{name}@{line}"
            while own in names:
                own += "_"
            material.set("name", own)
            names.add(own)
            recolored.append((name, line))
    mends = []
    if repeats:
        mends.append(
            f"{path}:{repeats[0][1]}: material {_listed(repeats)} is defined again at the top "
            f"level with the same content; dropped the repeat{'s' if len(repeats) > 1 else ''} "
            f"(Drake refuses a material defined twice)"
        )
    if recolored:
        mends.append(
            f"{path}:{recolored[0][1]}: visuals define material {_listed(recolored)} again with "
            f"other content than its first definition; each keeps its own color, under a name "
            f"of its own (Drake takes one definition per name)"
        )
    return mends


def _drop_transmissions_of_missing_joints(root: ET.Element, lines, path: str) -> str:
    """Drops each transmission that names a joint the file does not have."""
    joints = {child.get("name") for child in root if child.tag == "joint"}
    dropped = []
    for transmission in [child for child in root if child.tag == "transmission"]:
        missing = [j.get("name") for j in transmission.iter("joint") if j.get("name") not in joints]
        if missing:
            root.remove(transmission)
            dropped.append((transmission.get("name"), lines[transmission], missing))
    if not dropped:
        return ""
    listed = ", ".join(
        f"{name!r} (line {line}, joint {', '.join(map(repr, missing))})"
        for name, line, missing in dropped
    )
    return (
        f"{path}:{dropped[0][1]}: transmission{'s' if len(dropped) > 1 else ''} {listed} "
        f"{'name joints' if len(dropped) > 1 else 'names a joint'} the file does not have; "
        f"dropped {_them(dropped)} (Drake refuses {_them(dropped)})"
    )


def _drop_mimics(root: ET.Element, lines, path: str, locked: set[str]) -> str:
    """Drops the mimic couplings of `locked` joints (they are welded) and
    those of fixed joints (nothing to couple; Drake refuses them)."""
    fixed = []
    for joint in root.iter("joint"):
        for mimic in [child for child in joint if child.tag in _MIMICS]:
            if joint.get("name") in locked or mimic.get("joint") in locked:
                joint.remove(mimic)
            elif joint.get("type") == "fixed":
                joint.remove(mimic)
                fixed.append((joint.get("name"), lines[mimic]))
    if not fixed:
        return ""
    return (
        f"{path}:{fixed[0][1]}: fixed joint{'s' if len(fixed) > 1 else ''} {_listed(fixed)} "
        f"{'have' if len(fixed) > 1 else 'has'} a mimic; dropped {_them(fixed)} (a fixed joint "
        f"follows no other; Drake refuses it)"
    )


def _efforts(root: ET.Element, path: str) -> dict[str, float]:
    """The effort limit of each joint the file states; InputError for a
    floating base."""
    efforts = {}
    for joint in root.iter("joint"):
        if root.tag == "robot" and joint.get("type") in ("floating", "planar"):
            raise InputError(
                f"{path}: joint {joint.get('name')!r} is {joint.get('type')} (a floating "
                f"base); the laws take a fixed base and revolute or prismatic joints"
            )
        effort = joint.find("limit")
        value = effort.get("effort") if effort is not None else None
        if value is None:  # SDF: <axis><limit><effort>
            element = joint.find("axis/limit/effort")
            value = element.text if element is not None else None
        if value is not None and float(value) > 0:
            efforts[joint.get("name")] = float(value)
    return efforts


def _absolute(uri: str, file: Path) -> str:
    if "://" in uri or Path(uri).is_absolute():
        return uri
    return str((file.parent / uri).resolve())


def _scale_inertial(inertial: ET.Element, mass_scale: float):
    if mass_scale == 1.0:
        return
    mass, inertia = inertial.find("mass"), inertial.find("inertia")
    if mass is not None and "value" in mass.attrib:  # URDF: attributes
        mass.attrib["value"] = repr(float(mass.attrib["value"]) * mass_scale)
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if inertia is not None and key in inertia.attrib:
                inertia.attrib[key] = repr(float(inertia.attrib[key]) * mass_scale)
        return
    for element in [mass, *(inertia if inertia is not None else [])]:  # SDF: text
        if element is not None and element.text:
            element.text = repr(float(element.text) * mass_scale)


# -- Drake's parse ----------------------------------------------------------------


class _Capture(logging.Filter):
    """Keeps the warnings logged on pydrake's logger, and stops them there."""

    def __init__(self):
        super().__init__()
        self.messages: list[str] = []

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno != logging.WARNING:
            return True
        self.messages.append(record.getMessage())
        return False


_PARSING = threading.Lock()  # one capture at a time on the process-wide logger
_REPORTED: dict[Path, set[str]] = {}
"""The lines reported so far for each file (resolved), in this process."""

_ADVICE = (
    ("mimic", "remove that mimic or lock the joints it couples (--lock NAME=VALUE)"),
    ("not previously defined", "define that material there (a color or texture) or drop it"),
    ("must have a name attribute", "give the robot element a name attribute"),
)
"""What to do, by a phrase of Drake's error; otherwise: fix the file (there)."""


def add_description(parser: Parser, description: Description) -> list[ModelInstanceIndex]:
    """Parses `description` with `parser`, from its text; reports its mends
    and Drake's warnings once per file and process. Raises InputError, one
    line naming the user's file, its line and what to do, if Drake refuses
    it."""
    capture = _Capture()
    drake = logging.getLogger("drake")
    with _PARSING:
        drake.addFilter(capture)
        try:
            return parser.AddModelsFromString(description.text, description.kind)
        except RuntimeError as error:
            where, what = description.located(str(error))
            fix = "fix the file there" if where != description.path else "fix the file"
            advice = next((a for phrase, a in _ADVICE if phrase in what), fix)
            raise InputError(
                f"{where}: Drake cannot parse it: {what.rstrip('.')}; {advice}"
            ) from error
        finally:
            drake.removeFilter(capture)
            _report(description, capture.messages)


def _report(description: Description, drake_warnings: list[str]):
    """Logs the mends and, of Drake's warnings, those not reported before for
    this file: a summary as WARNING, each one as INFO."""
    seen = _REPORTED.setdefault(Path(description.path).resolve(), set())
    for mend in description.mends:
        if mend not in seen:
            seen.add(mend)
            LOGGER.warning(mend)
    new = {}  # line: what Drake says
    for message in drake_warnings:
        where, what = description.located(message)
        line = f"{where}: warning: {what}"
        if line not in seen:
            new[line] = what
    if not new:
        return
    seen.update(new)
    kinds = Counter(_kind(what) for what in new.values())
    listed = ", ".join(f"{kind} x{count}" for kind, count in kinds.items())
    more = "" if LOGGER.isEnabledFor(logging.INFO) else "; --verbose lists them"
    plural = "s" if len(new) > 1 else ""
    LOGGER.warning(
        f"{Path(description.path).name}: {len(new)} warning{plural} from Drake's parser "
        f"({listed}){more}"
    )
    for line in new:
        LOGGER.info(line)


_KINDS = (
    (r"The tag '([^']+)' found as a child of .* unsupported", "unsupported tag '{}'"),
    (r"The attribute '([^']+)' found in .* unsupported", "unsupported attribute '{}'"),
    (r"Ignoring unsupported SDFormat element in \w+: (\S+)", "unsupported element '{}'"),
    (r"'friction' attribute", "joint friction"),
    (r"mechanicalReduction", "gear reduction"),
    (r"type that isn't 'SimpleTransmission'", "transmission other than SimpleTransmission"),
    (r"Skipping transmission since it's attached to a fixed", "transmission of a fixed joint"),
    (r"CouldBePhysicallyValid|has invalid inertia", "physically invalid inertia"),
)
"""The kinds of Drake's parser warnings the summary groups by."""


def _kind(warning: str) -> str:
    for pattern, kind in _KINDS:
        match = re.search(pattern, warning)
        if match:
            return kind.format(*match.groups())
    first = warning.split(". ")[0].rstrip(".")
    return first if len(first) <= 60 else first[:57] + "..."

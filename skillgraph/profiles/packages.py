"""``package://`` URIs in URDFs: find the package folder, write a copy with absolute paths.

ROS URDFs name meshes as ``package://PKG/path``. Pinocchio, placo and PyBullet each resolve those
differently (or not at all), so a profile whose URDF has them is given a resolved copy: same XML,
every ``package://`` replaced by the absolute file path. Packages are searched in
``ROS_PACKAGE_PATH`` (folders that hold packages, or a package folder itself), then in the
``cmeel.prefix/share`` folder of every ``sys.path`` entry (where pip packages such as
``example-robot-data`` install theirs).
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import tempfile
from pathlib import Path

from skillgraph.errors import SkillGraphError

_URI = re.compile(r"package://([^/\"'<>\s]+)/([^\"'<>\s]*)")


class PackageNotFound(SkillGraphError):
    """A ``package://`` URI names a package or file that no search folder holds."""

    exit_code = 4

    def __init__(self, uri: str, searched: list[Path]):
        self.uri, self.searched = uri, searched
        shown = ", ".join(str(p) for p in searched) or "(none: set ROS_PACKAGE_PATH)"
        super().__init__(f"cannot resolve {uri}; searched {shown}")


def search_dirs() -> list[Path]:
    """Folders searched for packages, in order."""
    dirs = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    for entry in sys.path:
        share = Path(entry or ".") / "cmeel.prefix" / "share"
        if share.is_dir() and share not in dirs:
            dirs.append(share)
    return [d for d in dirs if d.is_dir()]


def resolve_package_uri(uri: str) -> Path:
    """Find the file a ``package://PKG/path`` URI names.

    Raises:
        PackageNotFound: listing the folders searched.

    """
    m = _URI.fullmatch(uri)
    if m is None:
        raise PackageNotFound(uri, [])
    pkg, rest = m.groups()
    dirs = search_dirs()
    for d in dirs:
        for root in (d / pkg, d) if d.name == pkg else (d / pkg,):
            if (root / rest).exists():
                return (root / rest).resolve()
    raise PackageNotFound(uri, dirs)


def has_package_uris(urdf: Path) -> bool:
    return "package://" in urdf.read_text()


def resolved_copy(urdf: Path, cache: Path | None = None) -> Path:
    """``urdf`` itself if it has no ``package://`` URI, else a resolved copy (cached by content).

    The copy goes to ``cache`` (default: ``$SKILLGRAPH_CACHE`` or ``~/.cache/skillgraph``)
    ``/urdf/``, written to a temporary file and renamed, so a reader never sees half of it.

    Raises:
        PackageNotFound: for the first URI that does not resolve.

    """
    text = urdf.read_text()
    if "package://" not in text:
        return urdf
    resolved = _URI.sub(lambda m: str(resolve_package_uri(m.group(0))), text)
    root = cache or Path(os.environ.get("SKILLGRAPH_CACHE", Path.home() / ".cache" / "skillgraph"))
    digest = hashlib.sha1(f"{urdf.resolve()}\n{resolved}".encode()).hexdigest()[:12]
    out = root / "urdf" / f"{urdf.stem}-{digest}.urdf"
    if out.is_file() and out.read_text() == resolved:
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        f.write(resolved)
    os.replace(tmp, out)
    return out

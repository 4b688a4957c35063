"""Resolving ``package://`` and ``file://`` URIs in robot files, by the ROS conventions.

A URDF from a ROS description package names its meshes ``package://<package>/<path>``. The
package directory is looked up, in this order, in the directories the user names
(``--package-path``, ``[robot] package_paths``), in ``ROS_PACKAGE_PATH`` (ROS 1: each entry is
a package or a directory holding packages), in ``AMENT_PREFIX_PATH`` (ROS 2: each entry is an
install prefix with ``share/<package>``), and finally among the directories above the robot
file itself (a URDF usually lives inside its own package).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from urllib.parse import unquote, urlparse


class PackageResolver:
    """Finds the files that ``package://`` and ``file://`` URIs in one robot file name.

    Args:
        robot_file: The URDF or MJCF file whose URIs are resolved (relative paths are relative
            to its directory).
        package_paths: Directories to search first: a package itself (its directory name or
            the ``<name>`` in its ``package.xml`` is the package name), or a directory holding
            packages.
        environ: The environment to read ``ROS_PACKAGE_PATH`` and ``AMENT_PREFIX_PATH`` from
            (the process's by default).
    """

    def __init__(
        self,
        robot_file: Path,
        package_paths: Sequence[str | Path] = (),
        environ: os._Environ[str] | dict[str, str] | None = None,
    ) -> None:
        env = os.environ if environ is None else environ
        self.robot_file = Path(robot_file)
        self.package_paths = tuple(Path(p).expanduser() for p in package_paths)
        self._ros = _split(env.get("ROS_PACKAGE_PATH", ""))
        self._ament = _split(env.get("AMENT_PREFIX_PATH", ""))
        self._found: dict[str, Path | None] = {}

    def resolve(self, uri: str) -> Path | None:
        """The file a URI or relative path names, or ``None`` when no such file exists."""
        if uri.startswith("package://"):
            package, _, rest = uri[len("package://") :].partition("/")
            root = self.package_directory(package)
            path = None if root is None else root / unquote(rest)
        elif uri.startswith("file://"):
            path = Path(unquote(urlparse(uri).path))
        else:
            path = Path(uri)
            if not path.is_absolute():
                path = self.robot_file.parent / path
        return path if path is not None and path.is_file() else None

    def package_directory(self, package: str) -> Path | None:
        """The directory of ROS package ``package``, or ``None`` when it is nowhere."""
        if package not in self._found:
            self._found[package] = self._search(package)
        return self._found[package]

    def searched(self, package: str) -> str:
        """Where :meth:`package_directory` looks for ``package``, for an error message."""
        places = [str(p) for p in self.package_paths]
        if self._ros:
            places.append("ROS_PACKAGE_PATH")
        if self._ament:
            places.append("AMENT_PREFIX_PATH")
        places.append(f"the directories above {str(self.robot_file)!r}")
        return ", ".join(places)

    def _search(self, package: str) -> Path | None:
        for directory in (*self.package_paths, *self._ros):
            found = _package_in(directory, package)
            if found is not None:
                return found
        for prefix in self._ament:
            candidate = prefix / "share" / package
            if candidate.is_dir():
                return candidate
        for parent in self.robot_file.resolve().parents:
            if _is_package(parent, package):
                return parent
        return None


def _split(value: str) -> tuple[Path, ...]:
    return tuple(Path(p) for p in value.split(os.pathsep) if p)


def _package_in(directory: Path, package: str) -> Path | None:
    """``directory`` itself if it is the package, else its child or ``share/`` entry."""
    if _is_package(directory, package):
        return directory
    for candidate in (directory / package, directory / "share" / package):
        if candidate.is_dir():
            return candidate
    return None


def _is_package(directory: Path, package: str) -> bool:
    if not directory.is_dir():
        return False
    if directory.name == package:
        return True
    manifest = directory / "package.xml"
    if manifest.is_file():
        try:
            text = manifest.read_text(errors="replace")
        except OSError:
            return False
        return f"<name>{package}</name>" in text.replace(" ", "")
    return False

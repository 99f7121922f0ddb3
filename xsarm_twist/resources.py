"""Locate the package's data files (urdf/, config/, dances/, launch/) wherever it is installed.

Looks, in order, in the source tree next to the package (a checkout or an editable install),
in the ament index share folder (a colcon workspace), and in ``<sys.prefix>/share/xsarm_twist``
(a regular pip install).
"""

from __future__ import annotations

import sys
from pathlib import Path

PACKAGE = "xsarm_twist"
_FOLDERS = ("urdf", "config", "dances", "launch")


def _candidates() -> list[Path]:
    roots = [Path(__file__).resolve().parent.parent]
    try:  # a ROS 2 workspace or installation
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            roots.append(Path(get_package_share_directory(PACKAGE)))
        except (PackageNotFoundError, OSError):  # OSError: AMENT_PREFIX_PATH unset (a plain venv)
            pass
    except ImportError:
        pass
    roots.append(Path(sys.prefix) / "share" / PACKAGE)
    return roots


def data_path(folder: str, name: str = "") -> Path:
    """Return the path of a shipped data file or folder.

    Args:
        folder: One of ``urdf``, ``config``, ``dances``, ``launch``.
        name: A file name inside that folder; empty for the folder itself.

    Raises:
        ValueError: ``folder`` is not one of the data folders.
        FileNotFoundError: no installed copy was found; the message lists where it looked.
    """
    if folder not in _FOLDERS:
        raise ValueError(f"folder must be one of {_FOLDERS}, got {folder!r}")
    tried = []
    for root in _candidates():
        path = root / folder / name if name else root / folder
        if path.exists():
            return path
        tried.append(str(path))
    raise FileNotFoundError(f"{folder}/{name} not found; looked in: " + ", ".join(tried))


def px100_description(robot_name: str = "px100") -> str:
    """The shipped PX100 URDF (``urdf/px100.urdf``) with its links named ``<robot_name>/...``.

    What Interbotix's ``xacro`` does with ``robot_name:=...``: ``px100/base_link`` becomes
    ``arm1/base_link`` for ``robot_name="arm1"``; joint names (``waist``, ...) and the ``world``
    link stay. ``robot_name`` is not checked here (the nodes check it).
    """
    import re

    text = data_path("urdf", "px100.urdf").read_text(encoding="utf-8")
    if robot_name == "px100":
        return text
    return re.sub(r'(\b(?:link|name)=")px100/', lambda m: f"{m.group(1)}{robot_name}/", text)

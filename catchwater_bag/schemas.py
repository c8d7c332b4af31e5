"""Message definitions as a bag embeds them: ``ros2msg`` text with every nested type, and the RIHS01 hash.

rosbag2's MCAP storage stores, per type, the type's own ``.msg`` text followed by one section per type it
uses (directly or not), each introduced by a line of 80 ``=`` and ``MSG: pkg/Type``. With that text a reader
decodes the CDR bytes without ROS installed (``mcap-ros2-support`` parses exactly this). The texts come from
the ``share/<pkg>/msg/*.msg`` files that the message packages install (this project's own ``catchwater_msgs``
included); the hash from the ``.json`` type description beside them, the same one publishers announce.
"""

from __future__ import annotations

import importlib
import json
import re
import sys
from functools import cache
from pathlib import Path

from ament_index_python.packages import get_package_share_directory

SEPARATOR = "=" * 80
BUILTIN_TYPES = frozenset(
    [
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    ]
)
_ARRAY = re.compile(r"\[[^\]]*\]$")
_BOUND = re.compile(r"<=\d+$")


class SchemaError(LookupError):
    """No installed definition for a message type."""


def _split(type_name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → (pkg, Type)."""
    parts = type_name.split("/")
    if len(parts) == 3 and parts[1] == "msg":
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise SchemaError(f"{type_name!r} is not a message type name (pkg/msg/Type)")


def _share(package: str) -> Path:
    """The package's share directory: in this environment's prefix (where the pip wheels and this project's
    interfaces install), else wherever the ament index (AMENT_PREFIX_PATH) says."""
    local = Path(sys.prefix) / "share" / package
    if local.is_dir():
        return local
    try:
        return Path(get_package_share_directory(package))
    except (LookupError, OSError):
        return local


def msg_files(package: str) -> list[Path]:
    """The installed ``.msg`` files of ``package`` (the project's own types: ``catchwater_msgs``)."""
    return sorted((_share(package) / "msg").glob("*.msg"))


def _msg_file(package: str, name: str, suffix: str) -> Path:
    path = _share(package) / "msg" / f"{name}{suffix}"
    if not path.is_file():
        raise SchemaError(f"no definition of {package}/msg/{name}: {path} does not exist")
    return path


def _field_types(text: str, package: str) -> list[str]:
    """The non-builtin types a .msg text uses, as pkg/Type (a bare name is of the same package)."""
    found = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        base = _BOUND.sub("", _ARRAY.sub("", line.split()[0]))
        if base in BUILTIN_TYPES:
            continue  # constants are always of a builtin type, so they end here too
        found.append(base if "/" in base else f"{package}/{base}")
    return found


@cache
def definition(type_name: str) -> str:
    """The concatenated ros2msg definition of ``type_name`` (``pkg/msg/Type``), nested types included."""
    package, name = _split(type_name)
    root = _msg_file(package, name, ".msg").read_text()
    sections: list[str] = []
    seen = {f"{package}/{name}"}
    pending = _field_types(root, package)
    while pending:
        dep = pending.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        dep_package, dep_name = _split(dep)
        text = _msg_file(dep_package, dep_name, ".msg").read_text()
        sections.append(f"{SEPARATOR}\nMSG: {dep}\n{text}")
        pending.extend(_field_types(text, dep_package))
    return "\n".join([root.rstrip("\n"), *[s.rstrip("\n") for s in sections]]) + "\n"


@cache
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of ``type_name`` from its installed type description ('' if none is installed)."""
    package, name = _split(type_name)
    try:
        description = json.loads(_msg_file(package, name, ".json").read_text())
    except (SchemaError, ValueError):
        return ""
    wanted = f"{package}/msg/{name}"
    for entry in description.get("type_hashes", []):
        if entry.get("type_name") == wanted:
            return str(entry.get("hash_string", ""))
    return ""


def message_class(type_name: str):
    """The generated Python class of ``pkg/msg/Type`` (rclpy needs it even for raw subscriptions)."""
    package, name = _split(type_name)
    try:
        return getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as exc:
        raise SchemaError(f"no Python message class for {type_name} in this environment ({exc})") from None

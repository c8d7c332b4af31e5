"""The nodes' parameters for one launch: the packaged defaults, the user's file and the launch's own
values, merged per node into the one ROS 2 parameters file every node of the launch reads."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import yaml


def demo_params_file() -> Path:
    """The demo's own game (catchwater_game/ops/session.yaml): a small world that is decided in minutes."""
    return Path(str(resources.files("catchwater_game") / "demo.yaml"))


def packaged_params() -> list[Path]:
    """The nodes' packaged defaults (catchwater_game/game.yaml, catchwater_sim/sim.yaml) that exist."""
    found = []
    for package, name in (("catchwater_game", "game.yaml"), ("catchwater_sim", "sim.yaml")):
        try:
            path = Path(str(resources.files(package) / name))
        except ModuleNotFoundError:
            continue
        if path.is_file():
            found.append(path)
    return found


def _read_params(path: Path) -> dict:
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise SystemExit(f"catchwater: {path} is not a ROS 2 parameters file (node name: ros__parameters: ...)")
    return data


def merged_params(user: Path | None, overrides: dict[str, dict] | None = None) -> dict:
    """The packaged defaults, then ``user``'s values, then ``overrides`` ({node: {name: value}}), per node."""
    if user is not None and not user.is_file():
        raise SystemExit(f"catchwater: parameters file {user} does not exist")
    merged: dict = {}
    sources = [_read_params(p) for p in [*packaged_params(), *([user] if user is not None else [])]]
    sources.append({node: {"ros__parameters": values} for node, values in (overrides or {}).items()})
    for source in sources:
        for node, section in source.items():
            target = merged.setdefault(node, {}).setdefault("ros__parameters", {})
            target.update(section.get("ros__parameters") or {})
    return merged


def write_params(data: dict, target: Path) -> Path:
    target.write_text(yaml.safe_dump(data, sort_keys=False))
    return target

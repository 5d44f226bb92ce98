"""Read a warehouse map from JSON into the frozen model, then validate it.

Maps ship as package data (``warehouse_maps/maps/<name>.json``); a path to
any other JSON file works too, so a user can try a map of their own.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import DuplicateIdError, MapNotFoundError, MapSchemaError, MapSyntaxError
from .model import (
    HEADINGS,
    Cargo,
    Heading,
    Node,
    Obstacle,
    ObstacleKind,
    Place,
    RobotStart,
    Track,
    WarehouseMap,
)
from .validate import validate_map

__all__ = ["load_map", "available_maps", "parse_map", "map_path"]

_KINDS: tuple[ObstacleKind, ...] = ("shelf", "ramp", "wall")


def available_maps() -> list[str]:
    """Names of the maps bundled with the package, sorted."""
    folder = resources.files("warehouse_maps").joinpath("maps")
    return sorted(
        entry.name[: -len(".json")] for entry in folder.iterdir() if entry.name.endswith(".json")
    )


def map_path(name_or_path: str | os.PathLike[str]) -> Path:
    """Resolve a bundled map name or a file path to the file to read."""
    text = os.fspath(name_or_path)
    candidate = Path(text)
    if candidate.suffix == ".json" or os.sep in text or candidate.is_file():
        if not candidate.is_file():
            raise MapNotFoundError(text, "no such map file")
        return candidate
    bundled = resources.files("warehouse_maps").joinpath("maps", f"{text}.json")
    if not bundled.is_file():
        raise MapNotFoundError(
            text, f"no bundled map of that name; expected one of {', '.join(available_maps())} or a .json path"
        )
    return Path(str(bundled))


def load_map(name_or_path: str | os.PathLike[str]) -> WarehouseMap:
    """Load and validate a map by bundled name (``"forklift"``) or by file path."""
    path = map_path(name_or_path)
    return parse_map(path.read_text(encoding="utf-8"), source=str(path))


def parse_map(text: str, source: str = "<map>") -> WarehouseMap:
    """Parse JSON text into a validated WarehouseMap; ``source`` names it in errors."""
    try:
        raw = json.loads(text, object_pairs_hook=_reject_duplicate_keys(source))
    except json.JSONDecodeError as exc:
        raise MapSyntaxError(
            f"{source}:{exc.lineno}:{exc.colno}", f"invalid JSON: {exc.msg}"
        ) from None
    warehouse = _build(raw, source)
    validate_map(warehouse)
    return warehouse


def _reject_duplicate_keys(source: str) -> Any:
    def hook(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, value in pairs:
            if key in out:
                raise DuplicateIdError(source, f"key {key!r} appears twice in one object")
            out[key] = value
        return out

    return hook


class _Reader:
    """Typed field access that names the JSON path of a bad field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, where: str, expected: str, found: object) -> MapSchemaError:
        return MapSchemaError(self.source, f"{where}: expected {expected}, found {found!r}")

    def obj(self, value: object, where: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(where, "an object", value)
        return value

    def lst(self, value: object, where: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(where, "a list", value)
        return value

    def field(self, container: dict[str, Any], key: str, where: str) -> Any:
        if key not in container:
            raise MapSchemaError(self.source, f"{where}: missing field {key!r}")
        return container[key]

    def string(self, value: object, where: str) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(where, "a non-empty string", value)
        return value

    def number(self, value: object, where: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, "a number", value)
        return float(value)

    def point(self, value: object, where: str) -> tuple[float, float]:
        items = self.lst(value, where)
        if len(items) != 2:
            raise self.fail(where, "[x, y] in metres", value)
        return self.number(items[0], f"{where}[0]"), self.number(items[1], f"{where}[1]")

    def heading(self, value: object, where: str) -> Heading:
        for heading in HEADINGS:
            if value == heading:
                return heading
        raise self.fail(where, "one of north, east, south, west", value)

    def objects(
        self, top: dict[str, Any], list_name: str, id_field: str, duplicate: str
    ) -> Iterator[tuple[str, dict[str, Any], str]]:
        """(JSON path, object, id) for each object of the optional list ``top[list_name]``.

        Each id is checked unique before the caller reads the rest of its
        object; ``duplicate`` is the message for a repeated one, with ``{}``
        (or ``{!r}``) where the id goes.
        """
        seen: set[str] = set()
        for i, item in enumerate(self.lst(top.get(list_name, []), list_name)):
            where = f"{list_name}[{i}]"
            obj = self.obj(item, where)
            ident = self.string(self.field(obj, id_field, where), f"{where}.{id_field}")
            if ident in seen:
                raise DuplicateIdError(self.source, duplicate.format(ident))
            seen.add(ident)
            yield where, obj, ident

    def kind(self, value: object, where: str) -> ObstacleKind:
        for kind in _KINDS:
            if value == kind:
                return kind
        raise self.fail(where, "one of shelf, ramp, wall", value)


def _build(raw: object, source: str) -> WarehouseMap:
    r = _Reader(source)
    top = r.obj(raw, "map")
    name = r.string(r.field(top, "name", "map"), "name")
    description = str(top.get("description", ""))
    track_width = r.number(top.get("track_width_m", 0.02), "track_width_m")
    if not 0 < track_width < 0.2:
        raise r.fail("track_width_m", "a width between 0 and 0.2 m", track_width)
    nodes = _nodes(r, top)
    tracks = _tracks(r, top)
    obstacles = [
        _obstacle(r, o, oid, where)
        for where, o, oid in r.objects(top, "obstacles", "id", "obstacle id {!r} is used twice")
    ]
    places = {
        node_id: _place(r, p, node_id, where)
        for where, p, node_id in r.objects(top, "places", "node", "node {} has two cargo places")
    }
    cargo = [
        Cargo(cid, r.string(r.field(c, "place", where), f"{where}.place"))
        for where, c, cid in r.objects(top, "cargo", "id", "cargo id {!r} is used twice")
    ]
    robots = [
        RobotStart(
            rid,
            r.string(r.field(s, "node", where), f"{where}.node"),
            r.heading(r.field(s, "heading", where), f"{where}.heading"),
        )
        for where, s, rid in r.objects(top, "robots", "id", "robot id {!r} is used twice")
    ]
    _check_ids_distinct(
        source,
        node=list(nodes),
        obstacle=[o.id for o in obstacles],
        cargo=[c.id for c in cargo],
        robot=[s.id for s in robots],
    )
    return WarehouseMap(
        name=name,
        description=description,
        track_width_m=track_width,
        nodes=nodes,
        tracks=tuple(tracks),
        obstacles=tuple(obstacles),
        places=places,
        cargo=tuple(cargo),
        robots=tuple(robots),
        source=source,
    )


def _nodes(r: _Reader, top: dict[str, Any]) -> dict[str, Node]:
    nodes: dict[str, Node] = {}
    for node_id, xy in r.obj(r.field(top, "nodes", "map"), "nodes").items():
        x, y = r.point(xy, f"nodes.{node_id}")
        nodes[node_id] = Node(node_id, x, y)
    return nodes


def _tracks(r: _Reader, top: dict[str, Any]) -> list[Track]:
    tracks: list[Track] = []
    seen: set[frozenset[str]] = set()
    for i, pair in enumerate(r.lst(r.field(top, "tracks", "map"), "tracks")):
        ends = r.lst(pair, f"tracks[{i}]")
        if len(ends) != 2:
            raise r.fail(f"tracks[{i}]", "[node, node]", pair)
        a, b = r.string(ends[0], f"tracks[{i}][0]"), r.string(ends[1], f"tracks[{i}][1]")
        key = frozenset((a, b))
        if key in seen:
            raise DuplicateIdError(r.source, f"track {a}-{b} is listed twice")
        seen.add(key)
        tracks.append(Track(a, b))
    return tracks


def _obstacle(r: _Reader, o: dict[str, Any], oid: str, where: str) -> Obstacle:
    (x0, y0), (x1, y1) = r.point(r.field(o, "min", where), f"{where}.min"), r.point(
        r.field(o, "max", where), f"{where}.max"
    )
    if not (x0 < x1 and y0 < y1):
        raise r.fail(where, "min below and left of max", [[x0, y0], [x1, y1]])
    return Obstacle(oid, r.kind(r.field(o, "kind", where), f"{where}.kind"), x0, y0, x1, y1)


def _place(r: _Reader, p: dict[str, Any], node_id: str, where: str) -> Place:
    if "side" not in p:
        raise MapSchemaError(r.source, f"{where}: cargo place at {node_id} has no facing side")
    return Place(
        node_id,
        r.string(r.field(p, "obstacle", where), f"{where}.obstacle"),
        r.heading(p["side"], f"{where}.side"),
    )


def _check_ids_distinct(source: str, **ids_by_kind: list[str]) -> None:
    """One id names one thing: a node, obstacle, cargo box and robot never share one."""
    all_ids: dict[str, str] = {}
    for kind, ids in ids_by_kind.items():
        for one in ids:
            if one in all_ids:
                raise DuplicateIdError(source, f"id {one!r} names both a {all_ids[one]} and a {kind}")
            all_ids[one] = kind

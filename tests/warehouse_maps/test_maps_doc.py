"""docs/maps.md stays true: its example loads, and it documents every field the maps use."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

import warehouse_maps as wm
from warehouse_maps.survey import expected_tracks

DOC = Path(__file__).resolve().parents[2] / "docs" / "maps.md"


def _json_blocks() -> list[str]:
    return re.findall(r"```json\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S)


def _example() -> str:
    # The one whole map among the snippets.
    whole = [block for block in _json_blocks() if block.lstrip().startswith("{\n")]
    assert len(whole) == 1, f"expected one complete example map in {DOC.name}, found {len(whole)}"
    return whole[0]


def test_the_example_map_loads_and_is_a_good_warehouse() -> None:
    m = wm.parse_map(_example(), source="docs/maps.md")
    assert {frozenset((t.a, t.b)) for t in m.tracks} == expected_tracks(m)
    assert m.places and m.cargo and m.robots


def _keys(value: Any, path: str, out: set[str]) -> None:
    """Every field path of a map: ``obstacles.kind``, ``robots.heading`` ..."""
    if isinstance(value, dict):
        for key, item in value.items():
            if path == "nodes":
                continue  # node ids, not fields
            field = f"{path}.{key}" if path else key
            out.add(field)
            _keys(item, field, out)
    elif isinstance(value, list):
        for item in value:
            _keys(item, path, out)


@pytest.mark.parametrize("name", wm.available_maps())
def test_every_field_of_a_bundled_map_is_documented(name: str) -> None:
    text = DOC.read_text(encoding="utf-8")
    fields: set[str] = set()
    _keys(json.loads(wm.map_path(name).read_text(encoding="utf-8")), "", fields)
    for field in sorted(fields):
        *section, key = field.split(".")
        assert f"`{key}`" in text, f"{name}: field {field} is not in docs/maps.md"
        if section:
            assert f"### `{section[0]}`" in text, f"{name}: no section for {section[0]} in docs/maps.md"


def test_the_documented_limits_are_the_loaders() -> None:
    text = DOC.read_text(encoding="utf-8")
    assert f"at most {wm.MAX_PLACE_GAP_M} m away (`MAX_PLACE_GAP_M`)" in text
    assert f"at least {wm.MIN_NODE_ROOM_M} m away (`MIN_NODE_ROOM_M`)" in text


def test_the_snippets_are_json_and_the_example_is_valid_as_a_file(tmp_path: Path) -> None:
    for block in _json_blocks():
        text = block.strip()
        # A snippet is an object, or one field of the top level ("nodes": {...}).
        json.loads(text if text.startswith("{") else "{" + text + "}")
    path = tmp_path / "square.json"
    path.write_text(_example(), encoding="utf-8")
    assert wm.load_map(path).name == "square"

"""A bad map gets a clear error naming the file and the fault."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

import warehouse_maps as wm


def good() -> dict[str, Any]:
    return json.loads(wm.map_path("forklift").read_text())


def write(tmp_path: Path, data: Any, name: str = "bad.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data) if not isinstance(data, str) else data)
    return path


def test_the_good_map_round_trips_through_a_file(tmp_path: Path) -> None:
    loaded = wm.load_map(write(tmp_path, good(), "copy.json"))
    assert loaded.name == "forklift"
    assert loaded.source.endswith("copy.json")


def test_track_through_a_shelf(tmp_path: Path) -> None:
    data = good()
    data["tracks"].append(["node3", "node11"])
    with pytest.raises(wm.TrackBlockedError, match=r"bad\.json: track node3-node11 crosses shelf shelf1"):
        wm.load_map(write(tmp_path, data))


def test_dangling_node(tmp_path: Path) -> None:
    data = good()
    data["nodes"]["node99"] = [-0.3, 1.8]
    with pytest.raises(wm.DanglingNodeError, match="node node99 has no track"):
        wm.load_map(write(tmp_path, data))


def test_cargo_place_with_no_facing_side(tmp_path: Path) -> None:
    data = good()
    del data["places"][0]["side"]
    with pytest.raises(wm.MapSchemaError, match="cargo place at node1 has no facing side"):
        wm.load_map(write(tmp_path, data))


def test_cargo_place_whose_side_does_not_face_its_obstacle(tmp_path: Path) -> None:
    data = good()
    data["places"][0]["side"] = "west"  # node1's ramp is to the east
    with pytest.raises(wm.PlaceError, match="facing west does not face ramp ramp"):
        wm.load_map(write(tmp_path, data))


def test_place_against_a_wall_is_rejected(tmp_path: Path) -> None:
    data = good()
    data["places"][0] = {"node": "node1", "obstacle": "wall-west", "side": "west"}
    with pytest.raises(wm.PlaceError, match="faces wall wall-west"):
        wm.load_map(write(tmp_path, data))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["obstacles"].append(copy.deepcopy(d["obstacles"][0])), "obstacle id 'ramp' is used twice"),
        (lambda d: d["cargo"].append({"id": "block1", "place": "node7"}), "cargo id 'block1' is used twice"),
        (lambda d: d["robots"].append({"id": "robot1", "node": "node2", "heading": "east"}), "robot id 'robot1'"),
        (lambda d: d["tracks"].append(["node2", "node1"]), "track node2-node1 is listed twice"),
        (lambda d: d["places"].append({"node": "node1", "obstacle": "ramp", "side": "east"}), "node node1 has two"),
        (lambda d: d["cargo"].append({"id": "node4", "place": "node7"}), "names both a node and a cargo"),
    ],
)
def test_duplicate_ids(tmp_path: Path, edit: Any, message: str) -> None:
    data = good()
    edit(data)
    with pytest.raises(wm.DuplicateIdError, match=message):
        wm.load_map(write(tmp_path, data))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["obstacles"].append({"id": "ramp"}), "obstacle id 'ramp' is used twice"),
        (lambda d: d["places"].append({"node": "node1"}), "node node1 has two cargo places"),
        (lambda d: d["cargo"].append({"id": "block1"}), "cargo id 'block1' is used twice"),
        (lambda d: d["robots"].append({"id": "robot1", "heading": "up"}), "robot id 'robot1' is used twice"),
    ],
)
def test_a_repeated_id_is_reported_before_the_rest_of_its_object_is_read(
    tmp_path: Path, edit: Any, message: str
) -> None:
    data = good()
    edit(data)
    with pytest.raises(wm.DuplicateIdError, match=message):
        wm.load_map(write(tmp_path, data))


def test_a_list_entry_that_is_not_an_object_names_its_place_in_the_file(tmp_path: Path) -> None:
    data = good()
    data["cargo"].append(["block2", "node7"])
    with pytest.raises(wm.MapSchemaError, match=r"cargo\[1\]: expected an object, found \['block2', 'node7'\]"):
        wm.load_map(write(tmp_path, data))


def test_lookups_of_what_a_map_lacks_raise_map_errors() -> None:
    m = wm.load_map("forklift")
    with pytest.raises(wm.MapLookupError, match=r"map 'forklift': expected a node among \['node1', .*found 'node99'"):
        m.node("node99")
    with pytest.raises(wm.MapLookupError, match=r"expected a robot among \['robot1'\], found 'robot9'"):
        m.robot("robot9")
    with pytest.raises(wm.MapLookupError, match=r"expected an obstacle among \['ramp', .*found 'shelf9'"):
        m.obstacle("shelf9")
    with pytest.raises(wm.MapLookupError, match=r"track node1-node2: expected one of its ends node1 or node2"):
        m.tracks[0].other("node3")
    with pytest.raises(wm.NoHeadingError, match=r"nodes node1 and node1 at two points, found both at \(0, 0\)"):
        m.heading_between("node1", "node1")
    # Still the builtin types that dictionary-style callers catch.
    with pytest.raises(KeyError):
        m.node("node99")
    with pytest.raises(ValueError):
        m.heading_between("node2", "node2")


def test_duplicate_node_key_in_json(tmp_path: Path) -> None:
    text = json.dumps(good()).replace('"node2": [0.0, 0.5]', '"node2": [0.0, 0.5], "node2": [0.0, 0.6]')
    with pytest.raises(wm.DuplicateIdError, match="key 'node2' appears twice"):
        wm.load_map(write(tmp_path, text))


def test_invalid_json_names_line_and_column(tmp_path: Path) -> None:
    with pytest.raises(wm.MapSyntaxError, match=r"bad\.json:2:\d+: invalid JSON"):
        wm.load_map(write(tmp_path, '{"name": "x",\n  "nodes": {,}}'))


@pytest.mark.parametrize(
    ("edit", "error", "message"),
    [
        (lambda d: d["tracks"].append(["node1", "node4"]), wm.TrackGeometryError, "diagonal"),
        (lambda d: d["tracks"].append(["node1", "nodeX"]), wm.UnknownReferenceError, "unknown node 'nodeX'"),
        (lambda d: d["cargo"].append({"id": "b9", "place": "node4"}), wm.UnknownReferenceError, "not a cargo place"),
        (lambda d: d["cargo"].append({"id": "b9", "place": "node6"}), wm.UnknownReferenceError, "both sit on"),
        (lambda d: d["robots"].append({"id": "r2", "node": "node4", "heading": "up"}), wm.MapSchemaError,
         "north, east"),
        (lambda d: d["nodes"].update(node3=[0.0, "one"]), wm.MapSchemaError, r"nodes\.node3\[1\]: expected a number"),
        (lambda d: d.pop("tracks"), wm.MapSchemaError, "missing field 'tracks'"),
        (lambda d: d["nodes"].update(node9=[0.5, 0.2]), wm.ObstructedNodeError, "node node9 lies inside ramp"),
        (lambda d: d["obstacles"][1].update(min=[0.3, 1.3]), wm.MapSchemaError, "min below and left of max"),
    ],
)
def test_other_faults(tmp_path: Path, edit: Any, error: type[wm.MapError], message: str) -> None:
    data = good()
    edit(data)
    with pytest.raises(error, match=message):
        wm.load_map(write(tmp_path, data))


def test_track_passing_through_a_node(tmp_path: Path) -> None:
    data = good()
    data["tracks"].append(["node1", "node3"])
    with pytest.raises(wm.TrackGeometryError, match="passes through node node2"):
        wm.load_map(write(tmp_path, data))


def test_disconnected_graph(tmp_path: Path) -> None:
    data = good()
    data["tracks"].remove(["node4", "node5"])
    data["tracks"].remove(["node10", "node12"])
    with pytest.raises(wm.DisconnectedMapError, match="cannot be reached from node1"):
        wm.load_map(write(tmp_path, data))


def test_unknown_map_name_lists_the_bundled_ones() -> None:
    with pytest.raises(wm.MapNotFoundError, match="expected one of forklift"):
        wm.load_map("no-such-map")
    with pytest.raises(wm.MapNotFoundError, match="no such map file"):
        wm.load_map("/nonexistent/dir/map.json")


def test_errors_share_one_base_and_carry_source_and_fault(tmp_path: Path) -> None:
    data = good()
    data["tracks"].append(["node3", "node11"])
    path = write(tmp_path, data)
    with pytest.raises(wm.MapError) as info:
        wm.load_map(path)
    assert info.value.source == str(path)
    assert "shelf1" in info.value.fault


def test_node_without_room_for_a_carrying_robot(tmp_path: Path) -> None:
    data = good()
    # shelf1's south face 0.10 m from node3 (node3-node11 is no track, so none is crossed)
    data["obstacles"][1]["min"] = [-0.2, 1.1]
    with pytest.raises(wm.ObstructedNodeError,
                       match=r"node node3: shelf shelf1 is 0\.100 m away facing north; expected at least 0\.15 m"):
        wm.load_map(write(tmp_path, data))

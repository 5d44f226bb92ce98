"""``--tree-format``: the plan tree as a rich tree, Graphviz DOT and JSON."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import shop

ROOT = Path(__file__).resolve().parents[2]
FORKLIFT = shop.domain_path("forklift")
EXAMPLE = shop.domain_path("forklift-example")


def _cli(fmt: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "shop", str(FORKLIFT), str(EXAMPLE), "--tree-format", fmt],
                          capture_output=True, text=True, timeout=120)


def test_text_shows_methods_branches_and_numbered_steps() -> None:
    proc = _cli("text")
    assert proc.returncode == 0
    lines = proc.stdout.splitlines()
    assert lines[0] == "EXAMPLE"
    assert "(UNLOAD ROBOT1 BLOCK1 NODE11)  UNLOAD / GO-THERE-FIRST" in lines[1]
    assert "(GOTO ROBOT1 NODE6)  GOTO / GOTO0--" in lines[2]
    assert lines[3].endswith("1. (!MOVE ROBOT1 NODE1 NODE6)") and lines[3].index("1.") > lines[2].index("(GOTO")
    assert lines[-1].endswith("4. (!PUTDOWN ROBOT1 BLOCK1 NODE11)")


def test_dot_is_a_digraph_of_the_tree() -> None:
    proc = _cli("dot")
    assert proc.returncode == 0
    text = proc.stdout
    assert text.startswith('digraph "EXAMPLE" {') and text.rstrip().endswith("}")
    labels = dict(re.findall(r'(n\d+) \[[^]]*label="([^"]*)"', text))
    edges = re.findall(r"(n\d+) -> (n\d+);", text)
    assert labels["n0"] == "(UNLOAD ROBOT1 BLOCK1 NODE11)\\nUNLOAD / GO-THERE-FIRST"
    children = [labels[b] for a, b in edges if a == "n0"]
    assert children == ["(GOTO ROBOT1 NODE6)\\nGOTO / GOTO0--", "2. (!PICKUP ROBOT1 BLOCK1)",
                        "(GOTO ROBOT1 NODE11)\\nGOTO / GOTO0--", "4. (!PUTDOWN ROBOT1 BLOCK1 NODE11)"]
    assert len(labels) == 7 and len(edges) == 6


def test_dot_quotes_what_would_end_a_label() -> None:
    from shop.plan import TreeNode
    from shop.terms import LispString
    from shop.tree_format import tree_dot

    node = TreeNode(("SAY", LispString('a "quoted" \\ word')), "SAY", "ONLY")
    assert r'label="(SAY \"a \\\"quoted\\\" \\\\ word\")\nSAY / ONLY"' in tree_dot([node])


def test_json_is_the_tree_per_plan() -> None:
    proc = _cli("json")
    assert proc.returncode == 0
    trees = json.loads(proc.stdout)
    root = trees[0][0]
    assert root["method"] == "UNLOAD" and root["branch"] == "GO-THERE-FIRST"
    assert [c.get("step") for c in root["children"]] == [
        None, "(!PICKUP ROBOT1 BLOCK1)", None, "(!PUTDOWN ROBOT1 BLOCK1 NODE11)"]


def test_the_readme_picture_is_drawn_from_the_current_dot() -> None:
    # the committed DOT is what the CLI prints today, and the README shows the SVG drawn from it
    assert (ROOT / "docs" / "img" / "forklift-plan-tree.dot").read_text() == _cli("dot").stdout
    svg = (ROOT / "docs" / "img" / "forklift-plan-tree.svg").read_text()
    assert "UNLOAD / GO&#45;THERE&#45;FIRST" in svg and "4. (!PUTDOWN ROBOT1 BLOCK1 NODE11)" in svg
    assert "docs/img/forklift-plan-tree.svg" in (ROOT / "README.md").read_text()

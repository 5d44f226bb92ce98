"""The design the code cites is in the repository: docs/design.md, and every cited section exists."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DESIGN = ROOT / "docs" / "design.md"
#: `docs/design.md, "Section"` or `docs/design.md ("Section")`: a citation that names a section.
_CITED_SECTION = re.compile(r'docs/design\.md,?\s*\(?"([^"\n]+)"')
_ANY_DESIGN = re.compile(r"(?<![\w/])DESIGN\.md")


def _tracked_text_files() -> list[Path]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.split()
    here = Path(__file__).resolve()
    return [ROOT / p for p in out if p.endswith((".py", ".md", ".sh", ".toml", ".txt")) and (ROOT / p).is_file()
            and (ROOT / p).resolve() != here]  # this file names the patterns it looks for


def _headings() -> set[str]:
    return {line.lstrip("#").strip() for line in DESIGN.read_text().splitlines() if line.startswith("#")}


def test_no_file_cites_a_design_outside_the_repository() -> None:
    offenders = [str(p.relative_to(ROOT)) for p in _tracked_text_files()
                 if _ANY_DESIGN.search(p.read_text(errors="replace"))]
    assert not offenders, f"these cite DESIGN.md, which is not in the repository (cite docs/design.md): {offenders}"


def test_every_cited_section_of_the_design_exists() -> None:
    headings = _headings()
    cited = {(str(p.relative_to(ROOT)), m.group(1)) for p in _tracked_text_files()
             for m in _CITED_SECTION.finditer(p.read_text(errors="replace"))}
    assert cited, "expected the tests and code to cite sections of docs/design.md"
    missing = sorted(c for c in cited if c[1] not in headings)
    assert not missing, f"cited sections that docs/design.md does not have: {missing}"

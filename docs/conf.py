"""Sphinx configuration of the gym-suspension docs (furo theme, Markdown pages via MyST).

``make docs`` builds them with warnings as errors. The env cards and the leaderboard page
are written by ``_scripts/gen_pages.py`` before the build reads any page.
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS.parent))
sys.path.insert(0, str(DOCS / "_scripts"))

import gen_pages  # noqa: E402

gen_pages.main()

project = "gym-suspension"
author = "the gym-suspension authors"
copyright = "2026, the gym-suspension authors"  # noqa: A001
extensions = ["myst_parser"]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "_scripts", "README.md"]
myst_heading_anchors = 3
html_theme = "furo"
html_title = "gym-suspension"
html_static_path: list[str] = []

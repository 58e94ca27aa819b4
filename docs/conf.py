"""Sphinx configuration of the gripforce documentation: the pages of ``docs/`` (MyST Markdown) and an API
reference generated from the numpydoc docstrings of every module under ``src/gripforce`` (``make docs``).

The build imports the modules (autodoc) but runs nothing: ``_ext/gripforce_docs.py`` fails it if any numba
function was compiled or loaded from the cache, i.e. if a module did real work at import.
"""

from __future__ import annotations

import functools
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # document this source tree, whatever else is installed
sys.path.insert(0, str(Path(__file__).resolve().parent / "_ext"))

import gripforce_docs  # noqa: E402

import gripforce  # noqa: E402

project = "gripforce"
author = "gripforce developers"
copyright = "gripforce developers"
release = gripforce.__version__
version = ".".join(release.split(".")[:2])

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.autosummary", "numpydoc", "gripforce_docs"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = ["_build"]

# MyST: heading anchors, so that links such as ``robustness.md#how-the-study-was-run`` resolve.
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# The reference: one page per module, generated on every build (``api/`` is not kept in git).
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections carry the types; signatures stay readable
autodoc_preserve_defaults = True
numpydoc_show_class_members = False  # the members are documented by autodoc below each class
numpydoc_class_members_toctree = False

# Every module's page documents what the module defines (``:ignore-module-all:``) and lists, linked to their
# definitions, the names its ``__all__`` re-exports (gripforce_docs.reexports): each object is described once.
autosummary_context = {"reexports": functools.partial(gripforce_docs.reexports)}  # a partial: picklable config

html_theme = "alabaster"
html_title = f"gripforce {release}"
html_static_path: list[str] = []

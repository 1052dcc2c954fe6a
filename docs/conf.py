"""Sphinx configuration of the qzsfric documentation.

Build (from the repository root, with qzsfric importable, e.g. after ``pip install '.[docs]'``)::

    python3 -m sphinx -W --keep-going -b html docs docs/_build/html

The gallery scripts (``docs/gallery_src/plot_*.py``) are executed during the build.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import qzsfric

project = "qzsfric"
author = "the qzsfric developers"
copyright = "the qzsfric developers, MIT licence"
release = qzsfric.__version__
version = release

extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "gallery_src", "Thumbs.db", ".DS_Store"]
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

# API reference: numpydoc docstrings; public names are documented as qzsfric.X.
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the numpydoc Parameters sections carry types and units
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

sphinx_gallery_conf = {
    "examples_dirs": "gallery_src",
    "gallery_dirs": "auto_gallery",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
}

html_theme = "furo"
html_title = f"qzsfric {release}"
html_static_path: list[str] = []

# Matplotlib in the gallery: no display.
warnings.filterwarnings("ignore", message="Matplotlib is currently using agg")
# numpydoc reports an unknown docstring section as a Python warning and drops the section:
# make it an error, as Sphinx's own warnings are (-W).
warnings.filterwarnings("error", message="Unknown section", category=UserWarning)

_BARS = re.compile(r"(?<![\\|])\|(?=[^|\s])([^|`]*?[^|\s\\])\|(?![|_])")


def _escape_bars(line: str) -> str:
    """|X1| in a docstring is the modulus, not an rST substitution: escape the bars."""
    parts = line.split("``")
    for i in range(0, len(parts), 2):  # outside ``literals`` only
        parts[i] = _BARS.sub(r"\\|\1\\|", parts[i])
    return "``".join(parts)


def _docstring_bars(app, what, name, obj, options, lines) -> None:
    lines[:] = [_escape_bars(line) for line in lines]


def _check_api_complete(app) -> None:
    """Every public name of qzsfric.__all__ must be in the API reference."""
    text = (Path(app.srcdir) / "api.rst").read_text()
    documented = set(re.findall(r"^\.\. \w+:: (\w+)", text, flags=re.M))
    missing = [n for n in qzsfric.__all__ if n not in documented and n != "__version__"]
    if missing:
        raise RuntimeError(f"docs/api.rst does not document qzsfric.{', qzsfric.'.join(missing)}")


def setup(app) -> None:
    app.connect("builder-inited", _check_api_complete)
    # before numpydoc (priority 500), on the raw docstring
    app.connect("autodoc-process-docstring", _docstring_bars, priority=100)

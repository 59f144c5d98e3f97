"""Sphinx configuration: narrative pages (docs/*.md, MyST), an API reference generated from the
numpydoc docstrings of every public ``__all__``, and the examples/ gallery (sphinx-gallery).

Build (warnings are errors, as in CI)::

    python -m pip install -e ".[docs]"
    IPMC_EXAMPLES_QUICK=1 python -m sphinx -j 2 -W --keep-going -b html docs docs/_build/html
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from _api import PUBLIC_MODULES, write_api_pages  # noqa: E402

import ipmc  # noqa: E402

project = "ipmc"
author = "The ipmc developers"
copyright = "the ipmc developers, BSD-3-Clause"  # noqa: A001 - Sphinx's name
release = ipmc.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "gallery/*.ipynb", "gallery/*.py", "gallery/*.zip", "**.md5"]
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

autosummary_generate = True
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()

sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples"),
    "gallery_dirs": str(HERE / "gallery"),
    "filename_pattern": r".*\.py",
    "ignore_pattern": r"__init__\.py",
    "download_all_examples": False,
    "remove_config_comments": True,
    "matplotlib_animations": False,
    "plot_gallery": "True",
    "within_subsection_order": "FileNameSortKey",
}

html_theme = "furo"
html_title = f"ipmc {release}"
# the sidebar lists the guides, the module pages of the reference and the gallery, not the page
# of every public object (depth 3): furo renders the whole navigation tree into every page, so
# with one page per object it cost 0.2 s a page, half of the build
NAVIGATION_DEPTH = 2


def _shallow_navigation(app, pagename, templatename, context, doctree) -> None:
    """Cap the depth of the ``toctree`` furo renders into each page's sidebar."""
    toctree = context.get("toctree")
    if toctree is None:
        return

    def shallow(**kwargs):
        depth = kwargs.get("maxdepth", -1)
        kwargs["maxdepth"] = NAVIGATION_DEPTH if depth < 1 else min(depth, NAVIGATION_DEPTH)
        return toctree(**kwargs)

    context["toctree"] = shallow


def setup(app) -> None:
    # before furo's own html-page-context handler (priority 500), which reads ``toctree``
    app.connect("html-page-context", _shallow_navigation, priority=400)


write_api_pages(HERE / "api")
for _name in PUBLIC_MODULES:
    importlib.import_module(_name)

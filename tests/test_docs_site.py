"""The documentation site: every public object has an entry in the built API reference.

Run after building the site (``.ci/run`` does both)::

    IPMC_EXAMPLES_QUICK=1 python -m sphinx -j 2 -W --keep-going -b html docs docs/_build/html
    python -m pytest -m docs tests/test_docs_site.py

These tests are marked ``docs`` (deselected by the default run, which does not build the site).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILD = Path(os.environ.get("IPMC_DOCS_BUILD", ROOT / "docs" / "_build" / "html"))

pytestmark = pytest.mark.docs


def _api_module():
    spec = importlib.util.spec_from_file_location("ipmc_docs_api", ROOT / "docs" / "_api.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def built() -> Path:
    if not (BUILD / "index.html").exists():
        pytest.fail(f"no built site at {BUILD}: build it first (see this module's docstring)")
    return BUILD


def test_every_public_object_has_a_reference_page(built):
    api = _api_module()
    missing = []
    for module in api.PUBLIC_MODULES:
        for name in api.public_names(module):
            page = built / "api" / "generated" / f"{module}.{name}.html"
            if not page.exists() or f'id="{module}.{name}"' not in page.read_text("utf-8"):
                missing.append(f"{module}.{name}")
    assert not missing, f"public objects without a reference entry: {missing}"


def test_every_example_is_in_the_gallery_with_its_figure(built):
    examples = sorted((ROOT / "examples").glob("*.py"))
    assert examples
    for script in examples:
        page = built / "gallery" / f"{script.stem}.html"
        assert page.exists(), f"{script.name} is not in the gallery"
    figures = list((built / "_images").glob("sphx_glr_*.png"))
    assert figures, "the gallery rendered no figure"


def test_narrative_pages_are_in_the_site(built):
    for md in sorted((ROOT / "docs").glob("*.md")):
        if md.stem == "index":
            continue
        assert (built / f"{md.stem}.html").exists(), f"docs/{md.name} is not in the site"

"""Sphinx configuration of the minitaxis documentation site.

Build it with the ``docs`` extra installed (``pip install -e '.[docs]'`` from the
clone): ``sphinx-build -W --keep-going -b html docs docs/_build/html``. The test
suite builds it the same way (``tests/test_sphinx.py``), so a warning fails CI.
"""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "docs" / "_ext"))  # cli_parser: the parser the CLI page shows

import minitaxis  # noqa: E402  (the version comes from the package, the one place it is set)

project = "minitaxis"
author = "the minitaxis developers"
copyright = "2026, " + author
release = minitaxis.__version__
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinxarg.ext",
]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_ext"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_default_options = {"members": True, "member-order": "bysource"}
autodoc_typehints = "description"
autodoc_mock_imports = []
napoleon_google_docstring = True
napoleon_numpy_docstring = True

html_theme = "furo"
html_title = "minitaxis " + release

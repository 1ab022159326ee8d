"""Sphinx configuration: the pages of docs/ in Markdown (MyST) and the API
reference from the docstrings (autodoc, numpy-style sections by napoleon).
The test suite builds it with warnings as errors (tests/test_docs.py)."""

import lentis

project = "lentis"
release = version = lentis.__version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build"]
myst_heading_anchors = 3
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # the signatures are in the docstrings' Parameters
napoleon_google_docstring = False
napoleon_numpy_docstring = True
html_theme = "alabaster"
html_title = f"lentis {release}"


def _escape_bars(app, what, name, obj, options, lines):
    """Docstrings write absolute values as |x| (plain text); reStructuredText
    would read them as substitutions: escape the bars, except in table rows."""
    import re
    for i, line in enumerate(lines):
        if not line.lstrip().startswith(("|", "+")):
            lines[i] = re.sub(r"\|([^|`\n]+)\|", r"\\|\1\\|", line)


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)

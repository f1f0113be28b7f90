"""Sphinx configuration: the guides in MyST Markdown, the API reference from the docstrings."""

from mpfc_drake import __version__

project = "mpfc-drake"
author = "mpfc-drake contributors"
release = version = __version__

extensions = ["myst_parser", "sphinx.ext.autodoc"]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build"]
myst_heading_anchors = 3  # [text](page.md#a-heading) links
myst_enable_extensions = ["dollarmath"]

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True

html_theme = "furo"
html_title = f"mpfc-drake {release}"


def _docstring_as_written(app, what, name, obj, options, lines):
    """The docstrings are plain text (ASCII math such as |u_i| and q', port diagrams): show
    them as written, in a literal block, instead of parsing them as reStructuredText."""
    text = [line.rstrip() for line in lines]
    while text and not text[-1]:
        text.pop()
    if text:
        body = ["   " + line if line else "" for line in text]
        lines[:] = [".. code-block:: text", "", *body, ""]


def setup(app):
    app.connect("autodoc-process-docstring", _docstring_as_written)

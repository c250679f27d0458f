"""Sphinx configuration of the drake_control documentation.

Build (strict: every warning is an error), from the repository root::

    pip install -e ".[docs]"
    python -m sphinx -W --keep-going docs docs/_build/html

The build makes what it shows (``docs/_ext/drake_docs.py``): the block diagram
of every shipped scenario from its built Drake diagram (graphviz's ``dot``),
the results tables (``drake-control compare``), the configuration and metric
tables, and a copy of ``notebooks/``, which myst-nb executes, so that the
pages carry their plots (the notebooks in git have no outputs).
"""

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

project = "drake_control"
author = "the drake_control authors"
copyright = "the drake_control authors, BSD-3-Clause"  # noqa: A001 (Sphinx's name)

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "drake_docs",
]

source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "_generated", "jupyter_execute", "**.ipynb_checkpoints"]
# The README's pictures stay where the README shows them (docs/*.png).
html_theme = "furo"
html_title = "drake_control"
html_static_path = []

# -- MyST and the notebooks -----------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "force"  # the notebooks in git have no outputs: run them every build
nb_execution_timeout = 600
nb_execution_raise_on_error = True  # a failing cell fails the build
nb_execution_show_tb = True
nb_merge_streams = True
# The notebooks' full horizons (their defaults): the plots are the ones they describe.
os.environ.pop("DRAKE_CONTROL_NOTEBOOK_DURATION", None)
os.environ.setdefault("MPLBACKEND", "module://matplotlib_inline.backend_inline")

# -- The API reference from the docstrings ----------------------------------------------
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True}
autodoc_class_signature = "mixed"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
add_module_names = False
# `name` in a docstring links to that object where it is documented (plain text elsewhere).
default_role = "py:obj"
# pydrake's own docstrings (inherited methods are not shown) and types outside
# this package are not cross-referenced: nitpicky mode stays off.
nitpicky = False
suppress_warnings = []

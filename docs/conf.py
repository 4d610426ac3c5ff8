"""Sphinx configuration of the roacert documentation.

Build with ``make -C docs html`` (runs the gallery examples) or
``make -C docs html-noplot`` (gallery pages without running them; also
``SPHINX_GALLERY_PLOT=0 make -C docs html``). Both are warning-free with ``-W``.
"""

import os
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import roacert  # noqa: E402

project = "roacert"
author = "roacert developers"
copyright = "roacert developers, BSD-3-Clause"
release = roacert.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb",
                    "auto_examples/*.py", "auto_examples/*.zip", "sg_execution_times.rst"]
root_doc = "index"
default_role = "literal"  # `x` is code, as in numpydoc docstrings

# -- autodoc / autosummary / numpydoc ----------------------------------------
autosummary_generate = True
autosummary_imported_members = True
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False  # autosummary tables come from the templates
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
# numpydoc's validator is off: it crashes on some members of numpydoc 1.11 under
# Sphinx 9 (``source_file_def_line``); malformed sections still warn, and -W makes
# any warning fail the build.
numpydoc_validation_checks = set()

# -- sphinx-gallery -----------------------------------------------------------
plot_gallery = os.environ.get("SPHINX_GALLERY_PLOT", "1").lower() not in ("0", "false", "no")
sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "within_subsection_order": "FileNameSortKey",
    "plot_gallery": plot_gallery,
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "matplotlib_animations": False,
    "show_memory": False,
    "min_reported_time": 1,
    "reset_modules": ("matplotlib",),
    "capture_repr": (),
    "backreferences_dir": "generated/backreferences",
    "doc_module": ("roacert",),
}
# Examples print progress and library notices; none of it is a documentation error.
warnings.filterwarnings("ignore", category=UserWarning,
                        message="Matplotlib is currently using agg")
warnings.filterwarnings("ignore", category=UserWarning, message="FigureCanvasAgg")



# -- HTML ---------------------------------------------------------------------
try:
    import pydata_sphinx_theme  # noqa: F401

    html_theme = "pydata_sphinx_theme"
    html_theme_options = {"navigation_with_keys": False, "show_prev_next": False}
except ImportError:  # the [docs] extra without the theme: Sphinx's default
    html_theme = "alabaster"
html_static_path = ["_static"]
html_title = f"roacert {release}"
html_show_sourcelink = False



def _skip_metadata_requests(app, what, name, obj, skip, options):
    """Hide scikit-learn's generated ``set_*_request`` methods (metadata routing):
    their docstrings point into scikit-learn's own glossary."""
    if name.startswith("set_") and name.endswith("_request"):
        return True
    return None


def setup(app):
    app.connect("autodoc-skip-member", _skip_metadata_requests)

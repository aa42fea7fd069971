"""Sphinx configuration of flightid's API reference, built from the docstrings.

    sphinx-build -W --keep-going -n docs/api build/api

No network at build time (no intersphinx): the reference links within flightid only.
"""

import sys
from pathlib import Path

# The package from this source tree, whether or not it is installed.
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))

from flightid import __version__

project = "flightid"
author = "flightid"
release = version = __version__
exclude_patterns = ["_build"]

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]
html_theme = "alabaster"
html_static_path: list[str] = []

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
python_use_unqualified_type_names = True

# numpydoc docstrings; parameter and attribute types are read as text ("ndarray (n, n+m)",
# "float or None"), not as cross-references, and the Attributes section is laid out as the
# Parameters section is (not as attribute entries that would repeat the dataclass fields).
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_param = False
napoleon_use_rtype = False
napoleon_use_keyword = False
napoleon_custom_sections = [("Attributes", "params_style")]

nitpicky = True
# Types outside flightid that signatures name: no inventory of numpy's or Python's documentation
# is at hand without the network, so these cannot link anywhere.
nitpick_ignore = [
    ("py:class", "numpy.ndarray"),
    ("py:class", "np.ndarray"),  # as the constructor of a NamedTuple spells it (its annotations unevaluated)
    ("py:class", "pathlib.Path"),
    ("py:class", "collections.abc.Callable"),
    ("py:class", "collections.abc.Mapping"),
]


def readable_factory_defaults(app, what, name, obj, options, signature, return_annotation):
    """A dataclass field with a default factory shows as ``=<factory>``, which is not Python:
    Sphinx then cannot parse the signature (nor link its types). Show ``...`` instead."""
    if signature and "<factory>" in signature:
        return signature.replace("<factory>", "..."), return_annotation
    return None


def setup(app):
    app.connect("autodoc-process-signature", readable_factory_defaults)

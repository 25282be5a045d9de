"""Load a script of this folder as a module, by its path (scripts are files, not a package).

Used by the validation sections and the tests that reuse a figure script's functions.
``scripts/`` is put on ``sys.path`` first so that a script may import its siblings
(e.g. ``fig3_basin_erasure`` imports ``orientale``).
"""

import importlib.util
import sys
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parent


def load_script(name: str):
    """Import ``scripts/<name>.py`` (``name`` may be ``"validation/scaling"``) and return it."""
    path = SCRIPTS / f"{name}.py"
    if str(SCRIPTS) not in sys.path:
        sys.path.insert(0, str(SCRIPTS))
    spec = importlib.util.spec_from_file_location(name.replace("/", "_"), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module

"""Load the pure-Python reference implementations kept beside the compiled cores' tests.

``test/<package>/reference_*.py`` are the readable implementations the numba kernels replaced;
the kernel tests compare against them bit for bit. The test folders are no packages, so a
reference is loaded from its file, once per run, under its module name.
"""

import importlib.util
from pathlib import Path
import sys
from types import ModuleType


def load_reference(path: Path) -> ModuleType:
    """Return the module of the reference file ``path`` (loaded on first use)."""
    name = path.stem
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]

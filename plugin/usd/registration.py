"""Registers the codeless diviseme USD schema with the plug registry on import."""

from __future__ import annotations

import warnings
from pathlib import Path

SCHEMA_DIR = Path(__file__).resolve().parents[2] / "usd_schema"
#: Schema names whose presence proves the registration took effect.
PROBE_TYPE = "DivisemeDatabase"
_registered = False


def schema_dir() -> Path:
    """The folder holding plugInfo.json, installed or in a checkout."""
    try:
        from diviseme import usd_schema

        return Path(usd_schema.__file__).resolve().parent
    except ImportError:  # pragma: no cover - only when the package is half-installed
        return SCHEMA_DIR


def register() -> bool:
    """Register the schema plugin once; harmless when it is already known.

    Must run before anything first uses ``Usd.SchemaRegistry`` (``import diviseme`` does
    it): the registry reads the plugins once. A broken plugInfo.json warns rather than
    making ``import diviseme`` fail, since the generator works without USD.
    """
    global _registered
    if _registered:
        return True
    folder = schema_dir()
    if not (folder / "plugInfo.json").is_file():
        return False
    try:
        from pxr import Plug, Tf
    except ImportError:  # usd-core absent: the generator still works without USD
        return False
    try:
        Plug.Registry().RegisterPlugins(str(folder))
    except Tf.ErrorException as exc:
        warnings.warn(f"diviseme: the USD schema in {folder} did not register: {exc}",
                      RuntimeWarning, stacklevel=2)
        return False
    _registered = True
    return True


def is_available() -> bool:
    """True when USD knows the diviseme schema (registered here or via PXR_PLUGINPATH_NAME)."""
    try:
        from pxr import Usd
    except ImportError:
        return False
    return Usd.SchemaRegistry().FindConcretePrimDefinition(PROBE_TYPE) is not None

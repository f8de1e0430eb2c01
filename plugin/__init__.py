"""diviseme: di-viseme lip sync for USD pipelines (Breen, Bowers & Welsh)."""

from .usd import pxr_ready as _pxr_ready

# USD loads only when something imports pxr; the schema and the bundled head's search
# path are set up then, before any stage is read
_pxr_ready.install()

__version__ = "0.1.0"

__all__ = ["__version__"]

"""diviseme: di-viseme lip sync for USD pipelines (Breen, Bowers & Welsh)."""

from .usd import placement as _placement
from .usd import registration as _schema_registration

_schema_registration.register()
_placement.add_search_path()  # before anything resolves an asset: the bundled head's folder

__version__ = "0.1.0"

__all__ = ["__version__"]

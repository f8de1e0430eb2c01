"""diviseme: di-viseme lip sync for USD pipelines (Breen, Bowers & Welsh)."""

from .usd import registration as _schema_registration

_schema_registration.register()

__version__ = "0.1.0"

__all__ = ["__version__"]

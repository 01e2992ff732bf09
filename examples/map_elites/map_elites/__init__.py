"""MAP-Elites with CMA-ES-tuned sine controllers: an example cuco-bench plugin (docs/plugins.md)."""

from .algorithm import MapElites, MapElitesConfig, measures
from .controller import SineController, tune_body

__all__ = ["MapElites", "MapElitesConfig", "SineController", "measures", "tune_body"]

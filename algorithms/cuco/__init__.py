"""CuCo and its variants: curriculum-based co-design of morphology and control (ICLR 2023)."""

from .algorithm import (
    VARIANTS,
    CuCo,
    CuCoConfig,
    CuCoController,
    CuCoCPPN,
    CuCoNAT,
    CuCoNCU,
    CuCoNIC,
    CuCoNID,
    CuCoNIDC,
    CuCoNIM,
)

__all__ = [
    "CuCo",
    "CuCoConfig",
    "CuCoController",
    "CuCoNCU",
    "CuCoNAT",
    "CuCoNIM",
    "CuCoNID",
    "CuCoNIC",
    "CuCoNIDC",
    "CuCoCPPN",
    "VARIANTS",
]

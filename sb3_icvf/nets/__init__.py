"""Networks: encoders, batched ensembles and the ICVF value heads."""

from sb3_icvf.nets.encoders import ENCODERS, ImpalaEncoder, build_encoder
from sb3_icvf.nets.ensemble import EnsembleLinear, EnsembleMLP
from sb3_icvf.nets.icvf_heads import VARIANTS, MonolithicICVF, MultilinearICVF, build_value_network

__all__ = [
    "ENCODERS",
    "VARIANTS",
    "EnsembleLinear",
    "EnsembleMLP",
    "ImpalaEncoder",
    "MonolithicICVF",
    "MultilinearICVF",
    "build_encoder",
    "build_value_network",
]

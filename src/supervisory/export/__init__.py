"""Export a sampled supervisor: dependency-free C source and an FMI 2.0 co-simulation FMU (docs/deployment.md).

Layer: above ``engine`` and ``analysis`` (it reads a DwellTimeFunction's closed form), below ``app``.
"""

from .c_source import export_c
from .fmu import export_fmu

__all__ = ["export_c", "export_fmu"]

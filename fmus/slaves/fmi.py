"""The pythonfmu runtime of the FMI standard this slave layer serves (:mod:`.standard`), under
one set of names, so that :mod:`.base` is written once for FMI 2.0 (pythonfmu 0.7) and FMI 3.0
(pythonfmu3 0.3).

``Slave`` is the runtime's base class, ``Status``/``Causality``/``Variability`` its enums, and
``VARIABLE`` maps our kinds ('Real', 'Integer', 'Boolean') to its variable classes. ``TYPES``
names each kind as the standard does (FMI 3.0's Float64 and Int32), which also names the
runtime's methods (``fmi3GetFloat64`` reaches ``get_float64``, ``fmi2GetReal`` ``get_real``);
:class:`~fmus.slaves.base.IwmSlave` provides both. ``PREFIX`` and :func:`call` name the FMI
functions in messages. Only the runtime of the FMU's own standard is imported: an FMI 3.0 FMU bundles
pythonfmu3 and need not find pythonfmu.
"""

from __future__ import annotations

from .standard import FMI_VERSION

__all__ = [
    "FMI_VERSION",
    "PREFIX",
    "TYPES",
    "VARIABLE",
    "Causality",
    "Slave",
    "Status",
    "Variability",
    "call",
]

if FMI_VERSION == "3.0":
    from pythonfmu3 import Fmi3Slave as Slave
    from pythonfmu3.enums import Fmi3Causality as Causality
    from pythonfmu3.enums import Fmi3Status as Status
    from pythonfmu3.enums import Fmi3Variability as Variability
    from pythonfmu3.variables import Boolean, Float64, Int32

    VARIABLE = {"Real": Float64, "Integer": Int32, "Boolean": Boolean}
    TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
    PREFIX = "fmi3"
elif FMI_VERSION == "2.0":
    from pythonfmu import Fmi2Slave as Slave
    from pythonfmu.enums import Fmi2Causality as Causality
    from pythonfmu.enums import Fmi2Status as Status
    from pythonfmu.enums import Fmi2Variability as Variability
    from pythonfmu.variables import Boolean, Integer, Real

    VARIABLE = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
    TYPES = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean"}
    PREFIX = "fmi2"
else:  # pragma: no cover - build.py writes only these
    raise ImportError(f"fmus/slaves/standard.py names FMI {FMI_VERSION!r}, neither 2.0 nor 3.0")


def call(name: str) -> str:
    """The FMI function ``name`` as this standard spells it: ``call("GetFMUstate")`` is
    ``fmi2GetFMUstate`` or ``fmi3GetFMUState``."""
    if PREFIX == "fmi3":
        name = name.replace("FMUstate", "FMUState").replace("DeSerialize", "Deserialize")
    return PREFIX + name

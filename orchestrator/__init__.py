"""iwm-cosim orchestrator: an fmpy-based master algorithm for the SSP-wired FMUs.

The small public API; see each module for details (docs/model.md, "The orchestrator" for semantics).
"""

from .errors import SimulationError, SspError, UserError
from .execution import Execution
from .manipulator import HoldInputs, NoEmc, SetValues
from .metrics import compute_metrics, percent_change
from .observer import Observer, read_recording, write_csv, write_parquet
from .runs import RunResult, run
from .scenarios import list_scenarios
from .ssp import SspArchive, read_system, validate_ssp, variants

__all__ = [
    "Execution",
    "HoldInputs",
    "NoEmc",
    "Observer",
    "RunResult",
    "SetValues",
    "SimulationError",
    "SspArchive",
    "SspError",
    "UserError",
    "compute_metrics",
    "list_scenarios",
    "percent_change",
    "read_recording",
    "read_system",
    "run",
    "validate_ssp",
    "variants",
    "write_csv",
    "write_parquet",
]

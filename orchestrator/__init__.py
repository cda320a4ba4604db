"""iwm-cosim orchestrator: an fmpy-based master algorithm for the SSP-wired FMUs.

The small public API; see each module for details (docs/model.md, "The orchestrator" for semantics).
"""

from orchestrator.core.errors import SimulationError, SspError, UserError
from orchestrator.core.execution import Execution
from orchestrator.core.manipulator import HoldInputs, NoEmc, SetValues
from orchestrator.core.observer import Observer, read_recording, write_csv, write_parquet
from orchestrator.core.ssp.read import SspArchive, read_system, validate_ssp, variants
from orchestrator.study.metrics import compute_metrics, percent_change
from orchestrator.study.scenario_run import RunResult, run
from orchestrator.study.scenarios import list_scenarios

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

"""The paper's study on the generic core: its runs (:mod:`.scenario_run`), scenarios, EMC
switch and UEF coupling, metrics, comparisons, convergence study, UEF characteristic and system FMU;
the paper's tables, figures, findings and report in :mod:`.paper`."""

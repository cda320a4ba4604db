"""The generic FMI/SSP co-simulation master: SSPs read and written (:mod:`.ssp`), a system
structure checked (:mod:`.structure`), run by an algorithm (:mod:`.execution`, :mod:`.algorithm`),
recorded (:mod:`.observer`), overridden (:mod:`.manipulator`); one run is a
:class:`~.simulation.RunSpec` (:mod:`.simulation`), in a child process (:mod:`.isolation`) or
swept on Dask (:mod:`.sweep`). Nothing here names a part of the car or imports the study
(docs/design.md, section 13)."""

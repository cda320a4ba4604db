"""SSP 1.0: reading and validation (:mod:`.read`), writing (:mod:`.write`), and an SSP's named
parameter sets (:mod:`.parameter_sets`)."""

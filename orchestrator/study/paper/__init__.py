"""The paper's study itself (``iwm-cosim paper``): its runs (:mod:`.jobs`), tables, figures,
findings and ``report.md`` (:mod:`.report`)."""

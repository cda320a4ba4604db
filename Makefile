# iwm-cosim: `make run` (the study) and `make test` work from a fresh clone with Python 3.11 + make.
# `make fmus` builds each FMU twice, FMI 2.0 (build/fmus) and FMI 3.0 (build/fmus/fmi3); `make ssp`
# packs both: build/ssp/IwmEv.ssp and build/ssp/IwmEv3.ssp.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
LOCK   := requirements.lock
UV     := uv==0.13.15
FMU_SOURCES := $(shell find fmus \( -name '*.py' -o -name '*.c' -o -name '*.h' \) -not -path '*/__pycache__/*')
FMU_STAMP   := build/fmus/.stamp
SSP_SOURCES := $(shell find ssp -type f 2>/dev/null) $(shell find orchestrator -name '*.py' 2>/dev/null)
SSP_STAMP   := build/ssp/.stamp

CONTAINER   := build/fmus/IwmEvSystem.fmu

.PHONY: venv lock fmus ssp container run test bench lint clean distclean

# The environment is pinned by requirements.lock (every package, every platform), used as pip
# constraints, so that a new release elsewhere cannot turn CI red; `make lock` refreshes it.
# ecospy's library needs Intel TBB, which the `tbb` wheel puts in $(VENV)/lib where the dynamic
# linker does not look: a start-up hook (tests/site/) loads that copy when ecospy is imported.
ECOS_TBB := tests/site/iwm_cosim_ecos_tbb.py tests/site/iwm-cosim-ecos-tbb.pth

venv: $(STAMP)
$(STAMP): pyproject.toml $(LOCK) $(ECOS_TBB)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q pip==26.3.1
	$(BIN)/python -m pip install -q -c $(LOCK) -e '.[test]'
	cp $(ECOS_TBB) "$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_path("purelib"))')"
	touch $@

lock:
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q $(UV)
	$(BIN)/uv pip compile pyproject.toml --extra test --extra sweep --universal --python-version 3.11 \
		--upgrade --no-header --output-file $(LOCK)

fmus: $(FMU_STAMP)
$(FMU_STAMP): $(STAMP) $(FMU_SOURCES)
	rm -rf build/fmus
	$(BIN)/python -m fmus.build --out build/fmus
	touch $@

ssp: $(SSP_STAMP)
$(SSP_STAMP): $(FMU_STAMP) $(SSP_SOURCES)
	$(BIN)/python -m orchestrator.core.pack --sources ssp --fmus build/fmus --name IwmEv.ssp --out build/ssp
	$(BIN)/python -m orchestrator.core.pack --sources ssp --fmus build/fmus/fmi3 --name IwmEv3.ssp --out build/ssp
	touch $@

# The whole coupled system as one FMU (DMPC variant, const_20), built with fmu-manipulation-toolbox.
container: $(CONTAINER)
$(CONTAINER): $(SSP_STAMP)
	$(BIN)/iwm-cosim container build/ssp/IwmEv.ssp --out $@

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint $(SSP_STAMP)
	$(BIN)/python -m pytest -n 2 -q

run: $(SSP_STAMP)
	$(BIN)/iwm-cosim paper --out results

bench: $(SSP_STAMP)
	$(BIN)/python -m benchmarks

# The C controller example (examples/skyhook_c): build/examples/SkyhookControllerC.fmu, compiled
# with $CC (else cc) against fmpy's FMI 2.0 headers.
.PHONY: example-c
example-c: $(STAMP)
	$(BIN)/python -m examples.skyhook_c.build --out build/examples

clean:
	rm -rf build results .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV) *.egg-info

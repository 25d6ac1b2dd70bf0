# The interpreter the venv is made from (docs/performance.md, "The interpreter"): the distribution's
# own CPython, /usr/bin/python3, where it is 3.10 or newer and can make a venv. Distributions build
# it with profile-guided and link-time optimisation; pyenv's default build of the same CPython
# (no --enable-optimizations, every call inside libpython through the PLT) ran a paper run ~19 %
# slower on these cores, the bench's work being interpreter work. Where there is no such
# /usr/bin/python3, python3 from PATH; the install says which it took. PY=... chooses any other.
SYSTEM_PY := /usr/bin/python3
PY ?= $(shell $(SYSTEM_PY) -c 'import sys, venv, ensurepip; sys.exit(sys.version_info < (3, 10))' >/dev/null 2>&1 && echo $(SYSTEM_PY) || echo python3)
# Python writes the bytecode of what it imports (some hosts set this variable, which would make
# every process of the bench and the tests compile its modules again)
unexport PYTHONDONTWRITEBYTECODE
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
INTERPRETER := $(VENV)/.interpreter

.PHONY: bench test install perf clean proto FORCE

# A venv made from another interpreter than PY (PY= changed, or a venv from before this rule) is
# made again from PY; the file changes only then, so an unchanged venv is not reinstalled.
$(INTERPRETER): FORCE
	@want="$$(command -v $(PY))" || { echo "make: PY=$(PY) is not an interpreter on this machine" >&2; exit 2; }; \
	if [ "$$(cat $@ 2>/dev/null)" != "$$want" ]; then \
	  rm -rf $(VENV) && mkdir -p $(VENV) && echo "$$want" > $@; fi

$(STAMP): pyproject.toml $(INTERPRETER)
	@echo "the venv's interpreter: $$(cat $(INTERPRETER)), Python $$($(PY) -c 'import platform; print(platform.python_version())')$(if $(filter $(SYSTEM_PY),$(PY)),, (not $(SYSTEM_PY): docs/performance.md, \"The interpreter\"))"
	$(PY) -m venv $(VENV)
	@# uv resolves, downloads and unpacks the wheels in parallel: 6 s for the ~90 packages from a
	@# cold cache where pip took 28 s of one core (fresh clone, 2 cores); like pip --no-compile it
	@# writes no bytecode, which the lines below write for what the bench imports
	$(BIN)/pip install --quiet uv
	$(BIN)/uv pip install --python $(BIN)/python --quiet -e '.[test]'
	@# The numba kernels compile into their cache once, as part of the build, rather than in every
	@# process that starts before the cache exists (docs/performance.md, jit_compile_s); on one
	@# core while the other writes the bytecode of the project's own modules and of the libraries'
	@# modules the bench imports. Without that bytecode a host that sets PYTHONDONTWRITEBYTECODE
	@# compiles them again in every process: 0.07 s of each lockstep run's start-up, 0.8 s of a
	@# campaign's first results.parquet (pyarrow imports pandas). Then a parquet write, for what
	@# pyarrow imports to write one (pandas, where installed), and the DBC parsed once into its
	@# cache (drivers/dbc_description.py), not by the first run.
	@$(BIN)/python -c "import hil.kernel as k; print(f'numba kernels compiled and cached in {k.warm_up():.1f} s')" & kernels=$$!; \
	$(BIN)/python -m compileall -q drivers hil station && \
	$(BIN)/python -c "import hil.bench_run, hil.world, hil.vehicle_link, hil.campaign.engine, station.app, distributed, rerun, hypothesis, can.interfaces.udp_multicast" && \
	$(BIN)/python -c "import io, pyarrow as pa, pyarrow.parquet as pq; pq.write_table(pa.table({'a': [1]}), io.BytesIO())" && \
	$(BIN)/python -c "from drivers.can_codec import CanCodec; CanCodec()"; s=$$?; \
	wait $$kernels && test $$s -eq 0
	touch $(STAMP)

install: $(STAMP)

# On a terminal: the operator's bench (TUI). In a script: headless lockstep, never hangs.
bench: $(STAMP)
	@if [ -t 0 ]; then $(BIN)/snorkel-hil bench; \
	else $(BIN)/snorkel-hil bench --headless --transport lockstep --scenario paper-5.1-square; fi

test: $(STAMP)
	@$(BIN)/python -c "from drivers.bus import vcan_available as v; print('HIL bus for this run:', 'vcan (SocketCAN vcan0)' if v() else 'udp_multicast in a private network namespace (no vcan here)')"
	@# The 3-minute soak waits on the wall clock and is meant to hold under load (tests/conftest.py):
	@# it starts first, in a pytest process of its own, and runs beside the lint, the CPU-bound
	@# pass 1 (one worker per core) and the start of pass 2 (wall-clock tests, a file per worker);
	@# its output follows pass 2. The in-process tests (conftest.py INPROCESS_FILES: no process,
	@# socket or wall clock) run in one more pytest process at SCHED_IDLE beside everything, on
	@# the CPU the passes leave idle. A failure skips the passes after it but still waits for the
	@# soak and the in-process tests, so that nothing they started is left running.
	@mkdir -p logs; t=$$(mktemp -d); \
	$(BIN)/python -m pytest -q -p no:cacheprovider --basetemp=$$t/soak -m soak > logs/make-test-soak.txt 2>&1 & soak=$$!; \
	echo "the soak started beside lint, pass 1 and pass 2 (its output: logs/make-test-soak.txt)"; \
	SNORKEL_TEST_SCHED_IDLE=1 $(BIN)/python -m pytest -q -p no:cacheprovider --basetemp=$$t/inproc -m inprocess > logs/make-test-inprocess.txt 2>&1 & inproc=$$!; \
	echo "the in-process tests started at SCHED_IDLE beside the passes (their output: logs/make-test-inprocess.txt)"; \
	ok=1; \
	echo "lint and type check beside pass 1 (their output follows it)"; \
	{ $(BIN)/ruff check drivers hil station tests && \
	  $(BIN)/ruff format --check drivers hil station tests && \
	  $(BIN)/mypy; } > logs/make-test-lint.txt 2>&1 & lint=$$!; \
	echo "pass 1: CPU-bound tests (-n 2)"; \
	$(BIN)/python -m pytest -q -n 2 --dist worksteal -m 'not realtime and not soak and not inprocess' || \
	  { ok=0; echo "pass 1 failed: pass 2 skipped"; }; \
	wait $$lint || { ok=0; echo "lint failed: pass 2 skipped"; }; \
	echo "--- lint and type check:"; cat logs/make-test-lint.txt; \
	if [ $$ok -eq 1 ]; then \
	  echo "pass 2: wall-clock tests (-n 3, a file per worker, longest first)"; \
	  $(BIN)/python -m pytest -q -n 3 --dist loadfile --no-loadscope-reorder -m realtime || ok=0; fi; \
	echo "waiting for the in-process tests to end"; wait $$inproc; i=$$?; echo "--- the in-process tests:"; cat logs/make-test-inprocess.txt; \
	echo "waiting for the soak to end"; wait $$soak; s=$$?; echo "--- the soak:"; cat logs/make-test-soak.txt; rm -rf $$t; \
	test $$ok -eq 1 && test $$i -eq 0 && test $$s -eq 0

perf: $(STAMP)
	$(BIN)/snorkel-hil perf

clean:
	rm -rf $(VENV) build *.egg-info

# Regenerate drivers/proto/*_pb2.py(i) (committed).  protoc comes from grpcio-tools in a
# throwaway venv so it never changes the runtime's protobuf; 1.86.0 bundles protoc 35.1,
# whose gencode (7.35.1) must be <= the protobuf runtime (pyproject: protobuf>=7.35,<8).
PROTOC_VENV := build/protoc-venv
GRPCIO_TOOLS := grpcio-tools==1.86.0
proto:
	test -x $(PROTOC_VENV)/bin/python || $(PY) -m venv $(PROTOC_VENV)
	$(PROTOC_VENV)/bin/pip install --quiet '$(GRPCIO_TOOLS)'
	$(PROTOC_VENV)/bin/python -m grpc_tools.protoc -I. --python_out=. --pyi_out=. drivers/proto/*.proto

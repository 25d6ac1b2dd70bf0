PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: bench test install perf clean proto

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

bench: $(STAMP)
	$(BIN)/snorkel-hil paper

test: $(STAMP)
	$(BIN)/python -m pytest -q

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

# HIL tests on SocketCAN vcan0 on a hosted Linux runner.
# Where no vcan exists (e.g. the dev container), `.ci/run` runs the same suite on the udp bus,
# each udp bus inside a private network namespace (see docs/can.md).
name: hil

on:
  push:
  pull_request:
  workflow_dispatch:

jobs:
  hil-vcan:
    runs-on: ubuntu-latest
    timeout-minutes: 30
    env:
      SNORKEL_BUS: vcan
    steps:
      - uses: actions/checkout@v4

      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"

      - name: vcan kernel module
        run: |
          sudo apt-get update
          sudo apt-get install -y linux-modules-extra-$(uname -r) can-utils iproute2

      - name: create vcan0
        run: sudo scripts/vcan-up

      - name: install
        run: make install PY=python3

      - name: HIL tests on vcan0
        # root: the netns tests (private namespaces for the udp bus) need CAP_SYS_ADMIN
        run: sudo -E env "PATH=$PATH" SNORKEL_BUS=vcan make test

      - name: CAN tests (codec, bus, netns)
        if: always()
        run: sudo -E env "PATH=$PATH" SNORKEL_BUS=vcan .venv/bin/python -m pytest tests/test_can_codec.py tests/test_can_bus.py -q -ra

      - name: campaign ci-smoke (lockstep cases on an embedded Dask cluster; junit.xml for the reporter)
        if: always()
        run: sudo -E env "PATH=$PATH" SNORKEL_BUS=vcan .venv/bin/snorkel-hil campaign ci-smoke --workers 2 --out logs/campaigns/ci-smoke

      - name: campaign results
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: campaign-ci-smoke
          path: logs/campaigns/ci-smoke/

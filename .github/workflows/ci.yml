# Users' CI on GitHub Actions: the tests over real SocketCAN (vcan), a short walk, and the timing budgets.
name: ci
on:
  push:
  pull_request:

jobs:
  bench:
    runs-on: ubuntu-24.04
    timeout-minutes: 45
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: vcan (kernel module and five interfaces)
        run: |
          sudo apt-get update
          sudo apt-get install -y "linux-modules-extra-$(uname -r)" can-utils
          sudo modprobe vcan
          for i in 0 1 2 3 4; do
            sudo ip link add dev "vcan$i" type vcan
            sudo ip link set up "vcan$i"
          done
      - name: install and test (the README's test command; SocketCAN tests run for real here)
        run: pip install -e ".[test]" && pytest
      - name: a short walk over SocketCAN, logged to MCAP
        run: johnnie-bench run walk --transport "socketcan:vcan*" --duration 4 --out out/walk.mcap
      - name: timing budgets
        run: johnnie-bench timing out/walk.mcap --budget budgets.toml
      - name: report
        if: always()
        run: johnnie-bench report out/walk.mcap -o out/report
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: bench-log-and-report
          path: out/

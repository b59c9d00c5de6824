"""Simulator throughput (SPEC 11): writes benchmarks/results/sim.json."""

from risknav.cli import main

if __name__ == "__main__":
    raise SystemExit(main(["bench", "sim", "--json", "benchmarks/results/sim.json"]))

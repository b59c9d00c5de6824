"""Scan perception accuracy (SPEC 4): writes benchmarks/results/perception.json."""

from risknav.cli import main

SCENARIOS = ["crossing-20", "towards-20", "ahead-20", "random-20", "train"]

if __name__ == "__main__":
    raise SystemExit(
        main(
            ["bench", "perception", "--scenario", *SCENARIOS, "--episodes", "5", "--with-noise"]
            + ["--json", "benchmarks/results/perception.json"]
        )
    )

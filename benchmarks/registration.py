"""Registration cost: one refinement iteration against the cloud and survey sizes, printed as a table.

Usage: .venv/bin/python benchmarks/registration.py [--repeat 5]

A wavy wall (10 x 8 m) is surveyed at N points and seen as a cloud of M points
1-3 cm off it; the table gives the median time of one refinement iteration
(closest points on the survey surface, signed distances, the move) and of
building the survey surface, on this machine's cores.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
import pandas as pd

from facade3d.register import SurveySurface, refine


def wall(points: int, rng: np.random.Generator) -> np.ndarray:
    xy = rng.uniform([0, 0], [10, 8], (points, 2))
    return np.column_stack([xy, 0.05 * np.sin(xy[:, 0]) * np.cos(xy[:, 1])])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(0)
    rows = []
    for survey_size in (250, 1000, 4000):
        survey = wall(survey_size, rng)
        times = []
        for _ in range(args.repeat):
            start = time.perf_counter()
            surface = SurveySurface(survey)
            times.append(time.perf_counter() - start)
        build = statistics.median(times)
        for cloud_size in (16_384, 65_536, 262_144):
            cloud = wall(cloud_size, rng) + [0, 0, 0.02]
            times = []
            for _ in range(args.repeat):
                start = time.perf_counter()
                refine(cloud, np.ones(cloud_size, bool), surface, np.array([5.0, 4.0, 15.0]), max_iterations=1)
                times.append(time.perf_counter() - start)
            rows.append(
                {
                    "survey points": survey_size,
                    "cloud points": cloud_size,
                    "surface build (s)": round(build, 4),
                    "one iteration (s, median)": round(statistics.median(times), 4),
                }
            )
    print(pd.DataFrame(rows).to_markdown(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark runner: ``make bench`` (or ``python bench/run.py [name ...]``).

Runs every ``bench/*_bench.py`` (or the named ones); each module's ``main()`` prints its own
medians, p99s and ratios to a target. Speed is measured here, never in timed unit tests.
The machine is shared and noisy: compare figures measured in one run, not across runs.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main(names: list[str]) -> int:
    paths = sorted(HERE.glob('*_bench.py'))
    if names:
        paths = [p for p in paths if p.stem.removesuffix('_bench') in names or p.stem in names]
    if not paths:
        print('no benchmarks found' + (f' named {names}' if names else ''))
        return 1
    for path in paths:
        print(f'== {path.stem}')
        start = time.perf_counter()
        load(path).main()
        print(f'   ({time.perf_counter() - start:.1f} s)\n')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))

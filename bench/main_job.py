"""The README's main command, timed as a user runs it: a fresh process each time, on a warm kernel cache.

    python bench/main_job.py [--runs 5]

Prints, over the runs (min / median / max): the time to the first line of output (the plan, printed before the
flight), the whole command's wall time, and the ratio of that wall time to the work the command cannot avoid:
the solve plus the flight (the longest flight's recording time; the flights of --compare-as-drawn fly at the
same time on two embedded vehicles). Run once beforehand so that the numba kernels are cached.
"""
from __future__ import annotations

import argparse
import re
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def main_command() -> list[str]:
    """The gcs-planner part of the README's main command (the line after ``<!-- main-command -->``)."""
    lines = README.read_text(encoding="utf-8").splitlines()
    line = lines[lines.index("<!-- main-command -->") + 2]
    command = line.split("&&")[-1].strip()
    return shlex.split(command)


def one_run(argv: list[str]) -> tuple[float, float, float]:
    """(seconds to the first stdout line, total seconds, seconds of solve + flight) of one run."""
    started = time.perf_counter()
    proc = subprocess.Popen(argv, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    first = None
    out = []
    for line in proc.stdout:
        if first is None:
            first = time.perf_counter() - started
        out.append(line)
    proc.wait()
    total = time.perf_counter() - started
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} exited {proc.returncode}")
    text = "".join(out)
    solve_ms = float(re.search(r"planned in ([0-9.]+) ms", text).group(1))
    flights = [float(s) for s in re.findall(r"samples, ([0-9.]+) s wall", text)]
    return first, total, solve_ms / 1000.0 + max(flights)


def spread(values: list[float]) -> str:
    return f"{min(values):.2f} / {statistics.median(values):.2f} / {max(values):.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    argv = main_command()
    argv[0] = str(Path(sys.executable).with_name(argv[0]))
    one_run(argv)  # warm the kernel cache and the page cache
    runs = [one_run(argv) for _ in range(args.runs)]
    first, total, work = (list(column) for column in zip(*runs))
    print(f"command: {' '.join(main_command())}")
    print(f"{args.runs} runs, min / median / max")
    print(f"first line of output   {spread(first)} s")
    print(f"whole command          {spread(total)} s")
    print(f"solve + flight         {spread(work)} s")
    print(f"wall / (solve+flight)  {spread([t / w for t, w in zip(total, work)])}")


if __name__ == "__main__":
    main()

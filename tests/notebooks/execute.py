"""Executes each notebook given (in a temporary copy, the committed file keeps no outputs) and
fails on the first cell that raises. Part of tests/run.sh.

Usage: python tests/notebooks/execute.py notebooks/*.ipynb
"""

import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient


def main() -> None:
    for path in map(Path, sys.argv[1:]):
        nb = nbformat.read(path, as_version=4)
        if any(c.get("outputs") for c in nb.cells if c.cell_type == "code"):
            sys.exit(f"notebooks: {path} is committed with outputs; clear them")
        start = time.monotonic()
        NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}).execute()
        print(f"notebooks: {path} ran in {time.monotonic() - start:.1f} s")


if __name__ == "__main__":
    main()

"""Execute one notebook the way Colab does: kernel in an empty working directory, notebook file
elsewhere. Prints the wall time of every code cell that took over a second, as JSON on the last line.

Usage: python run_notebook.py NOTEBOOK WORKDIR OUTPUT
"""

import json
import sys
import time

import nbformat
from nbclient import NotebookClient

notebook, workdir, output = sys.argv[1:4]
nb = nbformat.read(notebook, as_version=4)
client = NotebookClient(nb, timeout=1800, kernel_name="python3", resources={"metadata": {"path": workdir}})
started = time.perf_counter()
try:
    client.execute()
finally:
    nbformat.write(nb, output)
timings = {}
for index, cell in enumerate(nb.cells):
    execution = cell.get("metadata", {}).get("execution", {})
    if "iopub.execute_input" in execution and "shell.execute_reply" in execution:
        from datetime import datetime

        begin = datetime.fromisoformat(execution["iopub.execute_input"].replace("Z", "+00:00"))
        end = datetime.fromisoformat(execution["shell.execute_reply"].replace("Z", "+00:00"))
        if (end - begin).total_seconds() > 1:
            timings[f"cell {index}"] = round((end - begin).total_seconds(), 1)
print(json.dumps({"total_s": round(time.perf_counter() - started, 1), "cells": timings}))

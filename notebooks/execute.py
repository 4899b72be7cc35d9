"""Execute the notebooks and save them with their outputs (figures inline), so a code host shows them.

    python notebooks/execute.py                    # every notebooks/NN_*.ipynb, rewritten in place
    python notebooks/execute.py notebooks/06_half_car.ipynb    # only those named
    python notebooks/execute.py --out DIR          # write the executed copies into DIR, sources untouched

Run it from the environment tmdopt is installed in (the kernel is that interpreter: ``sys.executable -m
ipykernel_launcher``, whatever kernels Jupyter has registered elsewhere), after changing a notebook or code a
notebook shows, and commit the notebooks it rewrote. Each notebook runs in a fresh kernel whose working folder
is a new temporary folder (removed afterwards), so nothing is written into the checkout; a cell that fails, or
runs longer than --timeout seconds, stops the run with the error and leaves that notebook as it was.

What is saved is made to diff well when re-run: no execution timings (nbclient's record_timing off), no kernel
or Python version details in the metadata, the standard "python3" kernelspec, each cell's printed text as one
output (however the kernel's flushes split it), and the temporary folder's path in any output replaced by ".".
Figures are the matplotlib inline backend's PNGs at --dpi (default 80) under a fixed matplotlibrc (the user's own
matplotlib settings do not leak into the committed figures), which keeps a figure well under 300 KB and a
notebook under 1 MB; the script prints each notebook's size and largest image, and warns above those.

Needs nbclient, nbformat and ipykernel (the ``test`` extra).
"""

import argparse
import base64
import glob
import json
import os
import shutil
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
KERNELSPEC = {"display_name": "Python 3", "language": "python", "name": "python3"}
# language_info without "version": the rest names the language, the version only says which machine ran it
LANGUAGE_INFO_KEPT = ("name", "codemirror_mode", "file_extension", "mimetype", "nbconvert_exporter", "pygments_lexer")
MAX_FIGURE_BYTES = 300_000
MAX_NOTEBOOK_BYTES = 1_000_000


def notebooks() -> list:
    """The notebooks in this folder, in order (NN_name.ipynb)."""
    return sorted(glob.glob(os.path.join(HERE, "[0-9][0-9]_*.ipynb")))


def _kernel_manager(kernels: str):
    """A kernel manager whose "python3" kernel is this interpreter (a kernelspec in ``kernels``)."""
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    os.makedirs(os.path.join(kernels, "python3"), exist_ok=True)
    with open(os.path.join(kernels, "python3", "kernel.json"), "w") as f:
        json.dump({"argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                   "display_name": KERNELSPEC["display_name"], "language": "python"}, f)
    return KernelManager(kernel_name="python3", kernel_spec_manager=KernelSpecManager(kernel_dirs=[kernels]))


def _replace_in_outputs(nb, old: str, new: str) -> None:
    for cell in nb.cells:
        for out in cell.get("outputs", []):
            if "text" in out:
                out["text"] = out["text"].replace(old, new)
            if "traceback" in out:
                out["traceback"] = [line.replace(old, new) for line in out["traceback"]]
            for mime, value in out.get("data", {}).items():
                if mime.startswith("text/") and isinstance(value, str):
                    out["data"][mime] = value.replace(old, new)


def strip_volatile(nb) -> None:
    """Drop what changes from run to run but says nothing about the results (timings, versions)."""
    for cell in nb.cells:
        for key in ("execution", "ExecuteTime"):
            cell.metadata.pop(key, None)
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    info = nb.metadata.get("language_info", {})
    nb.metadata["language_info"] = {k: info[k] for k in LANGUAGE_INFO_KEPT if k in info}
    nb.metadata.pop("widgets", None)


def execute(path: str, timeout: int, dpi: int):
    """Run one notebook in a fresh kernel in a temporary working folder; return the executed notebook."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:  # start from a clean notebook: nothing of an earlier run survives
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
    scratch = tempfile.mkdtemp(prefix="tmdopt-notebook-")
    try:
        work, kernels = os.path.join(scratch, "work"), os.path.join(scratch, "kernels")
        os.makedirs(work)
        rc = os.path.join(scratch, "matplotlibrc")
        with open(rc, "w") as f:
            f.write(f"figure.dpi: {dpi}\nsavefig.dpi: figure\n")
        env = dict(os.environ, MATPLOTLIBRC=rc, MPLBACKEND="module://matplotlib_inline.backend_inline")
        km = _kernel_manager(kernels)
        # coalesce_streams: one stdout output per cell however the kernel's flushes split it (a stable diff)
        client = NotebookClient(nb, km=km, timeout=timeout, record_timing=False, coalesce_streams=True,
                                resources={"metadata": {"path": work}})
        try:
            client.execute(env=env)
        finally:  # the client leaves a kernel it did not start running: end it here
            if client.kc is not None:
                client.kc.stop_channels()
            if km.has_kernel:
                km.shutdown_kernel(now=True)
        _replace_in_outputs(nb, os.path.realpath(work), ".")
        _replace_in_outputs(nb, work, ".")
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    strip_volatile(nb)
    return nb


def sizes(nb) -> tuple:
    """(bytes of the saved notebook, bytes of its largest image)."""
    import nbformat

    images = [len(base64.b64decode(v)) for c in nb.cells for o in c.get("outputs", [])
              for m, v in o.get("data", {}).items() if m.startswith("image/") and m != "image/svg+xml"]
    return len((nbformat.writes(nb) + "\n").encode()), max(images, default=0)


def main(argv=None) -> int:
    import nbformat

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("notebooks", nargs="*", help="notebooks to execute (default: every notebooks/NN_*.ipynb)")
    ap.add_argument("--out", help="write the executed notebooks into this folder instead of in place")
    ap.add_argument("--timeout", type=int, default=600, help="seconds a cell may run (default 600)")
    ap.add_argument("--dpi", type=int, default=80, help="resolution of the inline figures (default 80)")
    args = ap.parse_args(argv)
    paths = [os.path.abspath(p) for p in args.notebooks] or notebooks()
    too_big = []
    for path in paths:
        t0 = time.perf_counter()
        nb = execute(path, args.timeout, args.dpi)
        target = os.path.join(args.out, os.path.basename(path)) if args.out else path
        if args.out:
            os.makedirs(args.out, exist_ok=True)
        nbformat.write(nb, target)
        size, image = sizes(nb)
        print(f"{os.path.basename(path)}: {time.perf_counter() - t0:.0f} s, {size / 1e3:.0f} KB, "
              f"largest image {image / 1e3:.0f} KB -> {target}", flush=True)
        if size > MAX_NOTEBOOK_BYTES or image > MAX_FIGURE_BYTES:
            too_big.append(os.path.basename(path))
    if too_big:
        print(f"over {MAX_NOTEBOOK_BYTES // 1000} KB per notebook or {MAX_FIGURE_BYTES // 1000} KB per figure: "
              + ", ".join(too_big) + " (lower --dpi or the figures' size)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

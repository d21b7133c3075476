"""Command line shared by the example scripts: ``--fast`` (or NGSGEL_FAST=1) and ``--out``."""
import argparse
import os


def parse(doc, name):
    """(fast, out) for an example: ``--fast`` or the environment variable NGSGEL_FAST=1 pick
    the short CI setting; ``--out DIR`` the output folder (default results/examples/NAME)."""
    ap = argparse.ArgumentParser(description=doc.strip().splitlines()[0])
    ap.add_argument("--fast", action="store_true",
                    help="short setting for CI (also NGSGEL_FAST=1): coarse mesh, short run")
    ap.add_argument("--out", default=os.path.join("results", "examples", name),
                    help="output folder")
    args = ap.parse_args()
    return args.fast or os.environ.get("NGSGEL_FAST") == "1", args.out

"""Helpers shared by the benchmark scripts: markdown lines (printed and collected), tables,
the output folder of a study and its CSV."""
import csv
import os
import tempfile

LINES = []


def out(s=""):
    print(s, flush=True)
    LINES.append(s)


def markdown_table(header, rows):
    """A markdown table as lines."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    return lines + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]


def table(header, rows):
    for line in markdown_table(header, rows):
        out(line)
    out()


def study_folder(args, default):
    """``--out``, else a temporary folder for ``--smoke`` (its numbers mean nothing), else
    ``default`` (the committed results)."""
    return args.out or (tempfile.mkdtemp() if args.smoke else default)


def write_csv(path, rows, fmt=None):
    """Rows (dicts with the same keys) as a CSV; ``fmt`` formats the float values. Returns
    the rows as written (the floats rounded by ``fmt``): tables made from them show the
    CSV's numbers, not a second rounding of the unrounded ones."""
    texts = [{k: (format(v, fmt) if fmt and isinstance(v, float) else v) for k, v in r.items()}
             for r in rows]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(texts)
    return [{k: (float(t[k]) if isinstance(v, float) else v) for k, v in r.items()}
            for r, t in zip(rows, texts)]


def e(x, digits=2):
    return f"{x:.{digits}e}"

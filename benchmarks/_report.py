"""Markdown helpers shared by the benchmark scripts: lines are printed and collected."""
LINES = []


def out(s=""):
    print(s, flush=True)
    LINES.append(s)


def table(header, rows):
    out("| " + " | ".join(header) + " |")
    out("|" + "|".join("---" for _ in header) + "|")
    for r in rows:
        out("| " + " | ".join(str(c) for c in r) + " |")
    out()


def e(x, digits=2):
    return f"{x:.{digits}e}"

"""Paste the benchmark tables of ``results/*/benchmark.md`` into README's Results section.

``python scripts/readme_results.py`` rewrites the part of README.md between
``<!-- results:begin -->`` and the ``### Speed and scale`` heading; ``--check`` exits 1 when it
is out of date (test/test_readme_results.py runs that). Each benchmark's sections are copied
unchanged, headings moved two levels down, under the command that made them.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
BEGIN = "<!-- results:begin -->"
END = "### Speed and scale"
#: Per benchmark: heading, the folder under results/, the sections pasted and (where it is not
#: ``dosoc benchmark <folder>``) the command that writes the report.
BENCHMARKS = (
    (
        "Synthetic benchmark (30 final-validation scenarios)",
        "synthetic",
        ("Targets", "Table 1", "Table 4", "Uncertainty", "Table 5:"),
    ),
    ("NASA PCoE, leave-one-battery-out", "nasa", ("Targets", "Table 3", "Uncertainty")),
    (
        "Panasonic 18650PF: held-out drive cycles at five temperatures",
        "panasonic",
        ("Targets", "Summary", "Published results"),
    ),
    (
        "Flat-OCV family with hysteresis (synthetic LFP-like cell, held-out seed)",
        "flat_ocv",
        ("FULL start", "MID start"),
        "python scripts/flat_ocv.py -o results/flat_ocv",
    ),
)


def sections(markdown: str) -> dict[str, str]:
    """The ``## `` sections of a report, by heading, each with its body."""
    parts = re.split(r"(?m)^## ", markdown)
    return {part.split("\n", 1)[0]: part for part in parts[1:]}


def block() -> str:
    """README's results block, made from the committed reports."""
    out = [BEGIN]
    for title, folder, wanted, *command in BENCHMARKS:
        report = sections((ROOT / "results" / folder / "benchmark.md").read_text(encoding="utf-8"))
        command = command[0] if command else f"dosoc benchmark {folder} -o results/{folder}"
        out += [
            f"### {title}",
            "",
            f"Command: `{command}` (from `results/{folder}/benchmark.md`).",
            "",
        ]
        for prefix in wanted:
            heading = next(h for h in report if h.startswith(prefix))
            out.append("#### " + report[heading].rstrip() + "\n")
    return "\n".join(out) + "\n"


def updated(readme: str) -> str:
    start, end = readme.index(BEGIN), readme.index(END)
    return readme[:start] + block() + readme[end:]


def main(argv: list[str]) -> int:
    readme = README.read_text(encoding="utf-8")
    new = updated(readme)
    if "--check" in argv:
        if new != readme:
            print("README.md results are out of date: run python scripts/readme_results.py", file=sys.stderr)
            return 1
        return 0
    README.write_text(new, encoding="utf-8")
    print(f"{README.name}: results block rewritten")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Paste the study reports' tables into README.md and docs/*.md, between markers that
name them:

    <!-- study-table: results/paper/table.md -->
    ...replaced by that file's content...
    <!-- /study-table -->

Run from the repo root after ``train.py study --report``:
``python scripts/paste_tables.py``.
"""

import re
from pathlib import Path

MARKED = re.compile(r"<!-- study-table: (\S+) -->\n.*?<!-- /study-table -->", re.S)


def paste(text: str) -> str:
    def block(match: re.Match) -> str:
        source = Path(match.group(1))
        if not source.is_file():  # a study still running: leave its placeholder
            return match.group(0)
        table = source.read_text().strip()
        return f"<!-- study-table: {match.group(1)} -->\n{table}\n<!-- /study-table -->"

    return MARKED.sub(block, text)


def main() -> None:
    pages = [Path("README.md"), *sorted(Path("docs").glob("*.md"))]
    pasted = 0
    for page in pages:
        text = page.read_text()
        found = MARKED.findall(text)
        if found:
            page.write_text(paste(text))
            pasted += len(found)
    if not pasted:
        raise SystemExit("no <!-- study-table: PATH --> markers in README.md or docs/*.md")
    print(f"pasted {pasted} tables")


if __name__ == "__main__":
    main()

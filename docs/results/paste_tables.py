"""Paste the study reports' tables into the README, between markers that name them:

    <!-- study-table: docs/results/paper/table.md -->
    ...replaced by that file's content...
    <!-- /study-table -->

Run from the repo root after ``train.py study --report``:
``python docs/results/paste_tables.py``.
"""

import re
from pathlib import Path

MARKED = re.compile(r"<!-- study-table: (\S+) -->\n.*?<!-- /study-table -->", re.S)


def paste(text: str) -> str:
    def block(match: re.Match) -> str:
        table = Path(match.group(1)).read_text().strip()
        return f"<!-- study-table: {match.group(1)} -->\n{table}\n<!-- /study-table -->"

    return MARKED.sub(block, text)


def main() -> None:
    readme = Path("README.md")
    text = readme.read_text()
    if not MARKED.search(text):
        raise SystemExit("README.md has no <!-- study-table: PATH --> markers")
    readme.write_text(paste(text))
    print(f"pasted {len(MARKED.findall(text))} tables")


if __name__ == "__main__":
    main()

"""The product's text speaks of the product: README, docs, code and tests carry no
development history (numbered rounds of work, issue numbers, branch names)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Words of a lab notebook, not of a user's guide. "session" alone is a Zenoh session,
#: so only a numbered or dated one counts.
HISTORY = re.compile(
    r"\b(session|sessions|round|issue)\s+#?\d+"
    r"|\bissue\s+#"
    r"|\bwip/[\w-]+"
    r"|\b(this|last|earlier|previous|next) session\b"
    r"|\bon main\b"
    r"|\bbranch (wip|main)\b",
    re.IGNORECASE,
)

SUFFIXES = {".py", ".md", ".yaml", ".yml", ".toml", ".dbc", ".json5", ".txt", ""}


def product_files() -> list[Path]:
    """Every tracked text file of the product (README, docs, code, tests, missions)."""
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout")
    files = []
    for name in out.stdout.splitlines():
        p = ROOT / name
        if p.suffix in SUFFIXES and p.is_file() and "tests/data/" not in name:
            files.append(p)
    return files


def history_lines(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if HISTORY.search(line)]


def test_the_pattern_finds_history_and_leaves_the_product_alone() -> None:
    # the samples are put together here, so that this file's own text carries none of them
    for words in (("measured in", "session", "7"), ("see", "issue", "3"), ("issue", "#12"),
                  ("branch", "wip" + "/step-pair"), ("merged", "on", "main"),
                  ("round", "2", "of tuning"), ("as", "this", "session", "found")):
        line = " ".join(words)
        assert history_lines(line), line
    for line in ("one Zenoh session per process", "the sessions are closed on exit",
                 "round the curve", "an issue of the CAN bus", "the main loop"):
        assert not history_lines(line), line


def test_no_development_history_in_the_product() -> None:
    found = []
    for p in product_files():
        for line in history_lines(p.read_text(errors="replace")):
            found.append(f"{p.relative_to(ROOT)}: {line[:120]}")
    assert not found, "\n".join(found)

"""The README's and the benchmark page's reference table are what the results files say."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("reference_table",
                                                  ROOT / "scripts" / "reference_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_pages_hold_the_table_of_the_results_files():
    mod = _module()
    for page in mod.PAGES:
        text = page.read_text()
        block = text[text.index(mod.START) + len(mod.START):text.index(mod.END)]
        assert block.strip() == mod.page_block(page).strip(), (
            f"{page.name}: reference_table.py --write")


def test_every_row_names_an_existing_results_file():
    mod = _module()
    for _, pattern, policy, _ in mod.ROWS + mod.BARE_ROWS:
        assert mod._report(pattern.format(suite="small"), policy) is not None, pattern

"""The reproduction report as a reader sees it: rendered by headless Chromium (the Debian package ``chromium``,
driven by Playwright from pip; ``.ci/run`` installs both). Skipped, saying why, where either is missing."""

import contextlib
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from jamrheo.reproduce import analyze_and_report, load_preset
from test_reproduce import TINY_PRESET, write_paper_like_table

CHROMIUM = os.environ.get("JAMRHEO_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"


def _playwright():
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed (pip install '.[test]')")
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium, as .ci/run does; or set JAMRHEO_CHROMIUM)")
    return sync_api


@contextlib.contextmanager
def _displayed(report: Path):
    """``(page, images, page_errors)`` of ``report`` loaded in headless Chromium; each image as the browser decoded
    (``complete``, natural ``width``) and laid it out (``shown``: its width on the page)."""
    sync_api = _playwright()
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        try:
            page = browser.new_page()
            page_errors: list[str] = []
            page.on("pageerror", lambda error: page_errors.append(str(error)))
            page.goto(report.as_uri(), wait_until="load")
            images = page.evaluate(
                "Array.from(document.images, image => ({alt: image.alt, complete: image.complete,"
                " width: image.naturalWidth, shown: image.getBoundingClientRect().width}))")
            yield page, images, page_errors
        finally:
            browser.close()


def test_report_displays_every_figure_and_table_in_chromium(tmp_path):
    _playwright()  # skip before the analysis where no browser can show its result
    table = write_paper_like_table(tmp_path / "results.csv")
    claims, report, analysis_error, _, figures = analyze_and_report(tmp_path, table, load_preset(TINY_PRESET))
    # Figs. 1-5 and the mu(I) figure, PNG and PDF (the paper-like table has no xi: no xi figure)
    assert analysis_error is None and len(figures) == 12

    with _displayed(report) as (page, images, page_errors):
        assert [image["alt"][:6] for image in images] == [f"Fig. {number}" for number in range(1, 6)] + ["μ(I): "]
        for image in images:  # decoded by the browser, and laid out with a size
            assert image["complete"] and image["width"] > 0 and image["shown"] > 0, image
        # the exponent table (6 rows: 2 models x 3 observables, ours beside Table I) and the claims tables
        assert page.locator("table#exponents tr").count() == 1 + 6
        assert "Table I" in page.locator("table#exponents").inner_text()
        assert page.locator("table#claims-summary tr").count() == 1 + 10  # the paper's eight, xi, the two forms
        assert page.locator("table#claims tr").count() == 1 + sum(len(claim.checks) for claim in claims)
        summary = page.locator("table#claims-summary").inner_text()
        for claim in claims:
            assert claim.verdict in summary
        assert page.locator("table#static tr").count() == 1 + 2
        assert page.locator("table#metadata").count() == 1
        assert page_errors == []


def _committed_reports() -> list[Path]:
    """The reports git tracks under docs/results (a campaign writing into docs/results meanwhile adds none), or,
    outside a git checkout, those present."""
    root = Path(__file__).resolve().parents[1]
    try:
        listed = subprocess.run(["git", "-C", str(root), "ls-files", "docs/results/*/report.html"],
                                capture_output=True, text=True, check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        return sorted(root.glob("docs/results/*/report.html"))
    return [root / path for path in listed]


COMMITTED_REPORTS = _committed_reports()


def _claims_md_verdicts(claims_md: Path) -> dict[str, str]:
    """Claim number -> verdict, from the summary table of a committed ``claims.md``."""
    verdicts = {}
    for line in claims_md.read_text().splitlines():
        match = re.match(r"^\| (\d+) \| .* \| \*\*(agrees|disagrees|undetermined)\*\* \|", line)
        if match:
            verdicts[match.group(1)] = match.group(2)
    return verdicts


@pytest.mark.skipif(not COMMITTED_REPORTS, reason="no committed reports under docs/results (not a source checkout)")
@pytest.mark.parametrize("report", COMMITTED_REPORTS, ids=lambda path: path.parent.name)
def test_a_committed_report_displays_in_chromium_and_agrees_with_its_claims_md(report):
    # What a reader opens is the committed file, not a report drawn from a synthetic table: every embedded figure
    # must decode and be laid out, the tables must be there, and its verdicts must be those of claims.md beside it.
    embedded = len(re.findall(r"<img ", report.read_text()))
    verdicts = _claims_md_verdicts(report.parent / "claims.md")
    assert embedded >= 5 and verdicts, (embedded, verdicts)
    with _displayed(report) as (page, images, page_errors):
        assert len(images) == embedded
        for image in images:
            assert image["complete"] and image["width"] > 0 and image["shown"] > 0, image
        for table in ("exponents", "claims", "metadata"):
            assert page.locator(f"table#{table} tr").count() > 1, table
        rows = page.evaluate(
            "Array.from(document.querySelectorAll('table#claims-summary tr'), row =>"
            " Array.from(row.cells, cell => cell.innerText))")
        shown = {cells[0]: cells[2] for cells in rows[1:]}
        assert shown == verdicts
        assert page_errors == []

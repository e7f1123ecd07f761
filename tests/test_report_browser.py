"""The reproduction report as a reader sees it: rendered by headless Chromium (the Debian package ``chromium``,
driven by Playwright from pip; ``.ci/run`` installs both). Skipped, saying why, where either is missing."""

import os
import shutil

import pytest

from jamrheo.reproduce import analyze_and_report, load_preset
from test_reproduce import TINY_PRESET, write_paper_like_table

CHROMIUM = os.environ.get("JAMRHEO_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"


def _playwright():
    sync_api = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed (pip install '.[test]')")
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium, as .ci/run does; or set JAMRHEO_CHROMIUM)")
    return sync_api


def test_report_displays_every_figure_and_table_in_chromium(tmp_path):
    sync_api = _playwright()
    table = write_paper_like_table(tmp_path / "results.csv")
    claims, report, analysis_error, _, figures = analyze_and_report(tmp_path, table, load_preset(TINY_PRESET))
    # Figs. 1-5 and the mu(I) figure, PNG and PDF (the paper-like table has no xi: no xi figure)
    assert analysis_error is None and len(figures) == 12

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
        finally:
            browser.close()

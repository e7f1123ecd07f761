"""``jamrheo report``: a self-contained HTML page (figures embedded) plus the PNG/PDF figures.

The pieces (``embedded_figure``, ``exponent_table``, ``metadata_table``, ``html_page``) are reused by the
reproduction report (``jamrheo.reproduce``).
"""

from __future__ import annotations

import base64
import html
import json
import math
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from jamrheo import io
from jamrheo.analysis import plots
from jamrheo.analysis.analyze import compared_with_table_i, low_density_regime
from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.table import (
    OBSERVABLES,
    models_in,
    read_table,
    row_dynamics,
    scaling_data,
)

PACKAGES = ("jamrheo", "numpy", "scipy", "numba", "matplotlib", "h5py", "dask", "signac")
STYLE = """body{font-family:sans-serif;max-width:1100px;margin:2em auto}img{max-width:100%}
table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:3px 8px;text-align:left;vertical-align:top}
.files{color:#666;font-size:small}.agrees{background:#e3f4e3}.disagrees{background:#f8dede}
.undetermined{background:#f2f2f2}"""
#: The scaling form and the meaning of the errors (``notation_text``).
NOTATION_TEXT = ("Scaling form O = |Φ|^a F±(γ/|Φ|^b), Φ = φ_J − φ (a = y_Φ, b = y_Φ/y_γ in Hatano's notation); "
                 "exponents minimise the Houdayer–Hartmann collapse quality (≈ 1 for a collapse consistent with the "
                 "error bars); stat: bootstrap over the state points within their error bars; sys: the largest shift "
                 "among the refits of docs/analysis.md (|Φ| window, rates dropped, φ_J fitted, |Φ| → 0 "
                 "extrapolation, correction to scaling, marked points excluded).")
TABLE_I_NOTE = " Table I values are Hatano's (N = 1000; effective exponents)."
NO_TABLE_I_NOTE = (" Hatano's Table I was measured with 3D inertial dynamics; these exponents are another "
                   "system's and are not compared with it.")


def _versions() -> dict[str, str]:
    found = {"python": platform.python_version()}
    for package in PACKAGES:
        try:
            found[package] = version(package)
        except PackageNotFoundError:
            found[package] = "not installed"
    return found


def _distinct(rows: list[dict[str, Any]], column: str) -> str:
    values = sorted({row[column] for row in rows if column in row and row[column] == row[column]}, key=str)
    return ", ".join(f"{value:g}" if isinstance(value, float) else str(value) for value in values) or "n/a"


def _seeds(rows: list[dict[str, Any]]) -> str:
    """The seeds behind ``rows``: a results table lists each state point's seeds in ``seeds`` (a JSON list, the
    seeds combined into that row); a runs table has one ``inputs.seed`` per row."""
    seeds: set[int] = set()
    for row in rows:
        listed = row.get("seeds")
        if isinstance(listed, str) and listed.startswith("["):
            seeds.update(int(seed) for seed in json.loads(listed))
        elif _finite(row.get("inputs.seed")):
            seeds.add(int(row["inputs.seed"]))
    return ", ".join(str(seed) for seed in sorted(seeds)) or "n/a"


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(value)


def _cell(value: Any, error: Any = None, systematic: Any = "absent", digits: int = 3) -> str:
    """"1.234 ± 0.050" or, where a systematic error is expected, "1.234 ± 0.050 ± 0.100" (stat ± sys), with a
    missing systematic error written out as "± n/a"; ``digits`` after the point."""
    if not _finite(value):
        return "–"
    text = f"{value:.{digits}f}" + (f" ± {error:.{digits}f}" if _finite(error) else "")
    if isinstance(systematic, str):
        return text
    return text + (f" ± {systematic:.{digits}f}" if _finite(systematic) else " ± n/a")


def embedded_figure(png: Path, title: str, caption: str = "") -> str:
    """A heading, the PNG embedded as a data URI, an optional caption and the names of the PNG and PDF files."""
    encoded = base64.b64encode(png.read_bytes()).decode("ascii")
    caption_html = f"<p>{html.escape(caption)}</p>" if caption else ""
    return (f"<h3>{html.escape(title)}</h3><img alt='{html.escape(title)}' src='data:image/png;base64,{encoded}'>"
            f"{caption_html}<p class='files'>{png.name}, {png.with_suffix('.pdf').name}</p>")


def notation_text(rows: list[dict[str, Any]]) -> str:
    """What the exponent table of ``rows`` shows, as text (Markdown): with Table I beside it, or why not (nothing
    about Table I without rows)."""
    if not rows:
        return NOTATION_TEXT
    return NOTATION_TEXT + (TABLE_I_NOTE if compared_with_table_i(rows) else NO_TABLE_I_NOTE)


def notation_html(rows: list[dict[str, Any]]) -> str:
    return "<p>" + html.escape(notation_text(rows)) + "</p>"


#: Columns of the exponent table, in both renderings (HTML header cells, Markdown header cells); the Table I
#: columns are left out for a system Table I was not measured in (``analyze.compared_with_table_i``).
_TABLE_I_COLUMNS = frozenset({"a, Table I", "b, Table I"})
_EXPONENT_COLUMNS = (
    ("observable", "observable"), ("model", "model"), ("a ± stat ± sys", "a ± stat ± sys"),
    ("a, Table I", "a, Table I"), ("b ± stat ± sys", "b ± stat ± sys"), ("b, Table I", "b, Table I"),
    ("y<sub>γ</sub> = a/b", "y_γ = a/b"), ("β = b − a", "β = b − a"), ("φ<sub>J</sub> used", "φ_J used"),
    ("φ<sub>J</sub> fitted ± stat ± sys", "φ_J fitted ± stat ± sys"), ("quality", "quality"), ("points", "points"),
)


def _columns(rows: list[dict[str, Any]]) -> list[int]:
    """Indices into _EXPONENT_COLUMNS shown for ``rows``."""
    with_table_i = compared_with_table_i(rows)
    return [index for index, (_, name) in enumerate(_EXPONENT_COLUMNS) if with_table_i or name not in _TABLE_I_COLUMNS]


def _exponent_cells(row: dict[str, Any]) -> list[str]:
    """One row of the exponent table as plain-text cells (the order of _EXPONENT_COLUMNS)."""
    if _finite(row.get("chi2_red")):
        quality = f"χ²/dof = {row['chi2_red']:.2f} ({row.get('dof', '?')})"
    else:
        quality = f"{row['quality']:.2f}" if _finite(row.get("quality")) else "–"
    return [
        str(row["observable"]), str(row["model"]), _cell(row["a"], row["a_err"], row.get("a_sys")),
        _cell(row["paper_a"], row["paper_a_err"]), _cell(row["b"], row["b_err"], row.get("b_sys")),
        _cell(row["paper_b"], row["paper_b_err"]),
        _cell(row["y_gamma"], row["y_gamma_err"], row.get("y_gamma_sys")),
        _cell(row["beta"], row["beta_err"], row.get("beta_sys")), _cell(row["phi_j"], row.get("phi_j_err"), digits=4),
        _cell(row.get("phi_j_fit"), row.get("phi_j_fit_err"), row.get("phi_j_fit_sys"), digits=4), quality,
        str(row["n_points"]),
    ]


def exponent_table(rows: list[dict[str, Any]]) -> str:
    """``<table id="exponents">``: our a, b (± stat ± sys, "n/a" where the analysis has no systematic error)
    beside Table I (3D inertial rows only), derived exponents, φ_J (used and fitted), the quality and the number
    of points."""
    shown = _columns(rows)
    header = "".join(f"<th>{_EXPONENT_COLUMNS[index][0]}</th>" for index in shown)
    cells = [_exponent_cells(row) for row in rows]
    body = "".join("<tr>" + "".join(f"<td>{html.escape(row[index])}</td>" for index in shown) + "</tr>"
                   for row in cells)
    return f"<table id='exponents'><tr>{header}</tr>{body}</table>"


def markdown_cell(text: str) -> str:
    """``text`` made safe for one cell of a Markdown table: pipes escaped, line breaks as spaces."""
    return text.replace("|", "\\|").replace("\n", " ")


def exponent_markdown(rows: list[dict[str, Any]]) -> str:
    """The exponent table of ``exponent_table`` as a Markdown table (for ``claims.md`` and READMEs)."""
    shown = _columns(rows)
    lines = ["| " + " | ".join(_EXPONENT_COLUMNS[index][1] for index in shown) + " |", "|" + "---|" * len(shown)]
    cells = [_exponent_cells(row) for row in rows]
    lines += ["| " + " | ".join(markdown_cell(row[index]) for index in shown) + " |" for row in cells]
    return "\n".join(lines) + "\n"


def metadata_table(rows: list[dict[str, Any]], table: Path, options: dict[str, Any],
                   extra: dict[str, str] | None = None) -> str:
    """Run metadata: the table, N, strains, dt, seeds, engine versions, analysis options, software versions."""
    metadata = {
        "results table": str(table), "state points": str(len(rows)),
        "N": _distinct(rows, "inputs.n"), "strain": _distinct(rows, "inputs.strain"),
        "transient strain": _distinct(rows, "inputs.transient"), "dt": _distinct(rows, "dt"),
        "seeds": _seeds(rows), "engine versions in table": _distinct(rows, "jamrheo_version"),
        "analysis options": ", ".join(f"{key}={value}" for key, value in options.items()),
        **(extra or {}),
        **{f"version of {name}": value for name, value in _versions().items()},
    }
    cells = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in metadata.items())
    return f"<table id='metadata'>{cells}</table>"


def html_page(title: str, body: str) -> str:
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{STYLE}</style></head><body>\n{body}\n</body></html>\n")


def write_report(table: Path, exponents: dict[str, Any], out_dir: Path) -> Path:
    """Figures into ``out_dir/figures`` (PNG and PDF) and ``out_dir/report.html`` with the PNGs embedded."""
    rows = read_table(table)
    figures_dir = out_dir / "figures"
    fits: dict[str, dict[str, Any]] = {}
    for row in exponents["exponents"]:
        fits.setdefault(row["observable"], {})[row["model"]] = row
    sections = []
    # guides of a table that mixes dynamics would be wrong for some panels: none then
    dynamics = {row_dynamics(row) for row in rows}
    shared = dynamics.pop() if len(dynamics) == 1 else None
    for observable in OBSERVABLES:
        guides = plots.default_guides(observable, shared) if shared else ()
        datasets = {}
        for model in models_in(rows):
            try:
                datasets[model] = scaling_data(rows, model, observable)
            except CollapseError:
                continue
        if not datasets:
            continue
        for kind in ("flow", "collapse"):
            target = figures_dir / f"{kind}_{observable}"
            if kind == "flow":
                written = plots.flow_curves(datasets, observable, target)
            else:
                written = plots.collapse(datasets, fits.get(observable, {}), observable, target, guides=guides)
            title = ("Flow curves" if kind == "flow" else "Data collapse") + f": {observable}"
            sections.append(embedded_figure(written[0], title))
    bagnold = "".join(
        f"<li>{html.escape(model)}, φ = {check['phi']:g}: d log S / d log γ = "
        f"{_cell(check['slope'], check['slope_err'])} ({html.escape(low_density_regime(check))})</li>"
        for model, check in exponents["bagnold"].items()
    )
    problems = "".join(f"<li>{html.escape(error)}</li>" for error in exponents["errors"])
    body = f"""<h1>jamrheo: rheology near jamming</h1>
{notation_html(exponents["exponents"])}
<h2>Exponents</h2>
{exponent_table(exponents["exponents"])}
<ul>{bagnold}</ul>
{"<h3>Not collapsed</h3><ul>" + problems + "</ul>" if problems else ""}
<h2>Figures</h2>
{"".join(sections)}
<h2>Run metadata</h2>{metadata_table(rows, table, exponents["options"])}"""
    target = out_dir / "report.html"
    with io.atomic_path(target) as temporary:
        temporary.write_text(html_page("jamrheo report", body))
    return target

"""``jamrheo report``: a self-contained HTML page (figures embedded) plus the PNG/PDF figures."""

from __future__ import annotations

import base64
import html
import math
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from jamrheo import io
from jamrheo.analysis import plots
from jamrheo.analysis.collapse import CollapseError
from jamrheo.analysis.table import OBSERVABLES, models_in, read_table, scaling_data

PACKAGES = ("jamrheo", "numpy", "scipy", "numba", "matplotlib", "h5py", "dask", "signac")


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


def _cell(value: Any, error: Any = None) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if error is None or (isinstance(error, float) and not math.isfinite(error)):
        return f"{value:.3f}"
    return f"{value:.3f} ± {error:.3f}"


def write_report(table: Path, exponents: dict[str, Any], out_dir: Path) -> Path:
    """Figures into ``out_dir/figures`` (PNG and PDF) and ``out_dir/report.html`` with the PNGs embedded."""
    rows = read_table(table)
    figures_dir = out_dir / "figures"
    fits: dict[str, dict[str, Any]] = {}
    for row in exponents["exponents"]:
        fits.setdefault(row["observable"], {})[row["model"]] = row
    sections = []
    for observable in OBSERVABLES:
        datasets = {}
        for model in models_in(rows):
            try:
                datasets[model] = scaling_data(rows, model, observable)
            except CollapseError:
                continue
        if not datasets:
            continue
        for kind, make in (("flow", plots.flow_curves), ("collapse", None)):
            target = figures_dir / f"{kind}_{observable}"
            if make is not None:
                written = make(datasets, observable, target)
            else:
                written = plots.collapse(datasets, fits.get(observable, {}), observable, target)
            png = written[0]
            encoded = base64.b64encode(png.read_bytes()).decode("ascii")
            title = ("Flow curves" if kind == "flow" else "Data collapse") + f": {observable}"
            sections.append(f"<h3>{html.escape(title)}</h3><img alt='{html.escape(title)}' "
                            f"src='data:image/png;base64,{encoded}'><p class='files'>{png.name}, "
                            f"{png.with_suffix('.pdf').name}</p>")
    table_rows = "".join(
        f"<tr><td>{html.escape(row['observable'])}</td><td>{html.escape(row['model'])}</td>"
        f"<td>{_cell(row['a'], row['a_err'])}</td><td>{_cell(row['paper_a'], row['paper_a_err'])}</td>"
        f"<td>{_cell(row['b'], row['b_err'])}</td><td>{_cell(row['paper_b'], row['paper_b_err'])}</td>"
        f"<td>{_cell(row['y_gamma'], row['y_gamma_err'])}</td><td>{_cell(row['beta'], row['beta_err'])}</td>"
        f"<td>{_cell(row['phi_j'], row['phi_j_err'])}</td><td>{row['quality']:.2f}</td><td>{row['n_points']}</td></tr>"
        for row in exponents["exponents"]
    )
    bagnold = "".join(
        f"<li>{html.escape(model)}, φ = {check['phi']:g}: d log S / d log γ = "
        f"{_cell(check['slope'], check['slope_err'])} (Bagnold: 2)</li>"
        for model, check in exponents["bagnold"].items()
    )
    problems = "".join(f"<li>{html.escape(error)}</li>" for error in exponents["errors"])
    metadata = {
        "results table": str(table), "state points": str(len(rows)),
        "N": _distinct(rows, "inputs.n"), "strain": _distinct(rows, "inputs.strain"),
        "transient strain": _distinct(rows, "inputs.transient"), "dt": _distinct(rows, "dt"),
        "seeds": _distinct(rows, "inputs.seed"), "engine versions in table": _distinct(rows, "jamrheo_version"),
        "analysis options": ", ".join(f"{key}={value}" for key, value in exponents["options"].items()),
        **{f"version of {name}": value for name, value in _versions().items()},
    }
    meta_rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in metadata.items())
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>jamrheo report</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}img{{max-width:100%}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:left}}
.files{{color:#666;font-size:small}}</style></head><body>
<h1>jamrheo: rheology near jamming</h1>
<p>Scaling form O = |Φ|<sup>a</sup> F<sub>±</sub>(γ/|Φ|<sup>b</sup>), Φ = φ<sub>J</sub> − φ
(a = y<sub>Φ</sub>, b = y<sub>Φ</sub>/y<sub>γ</sub> in Hatano's notation); exponents minimise the
Houdayer–Hartmann collapse quality (≈ 1 for a collapse consistent with the error bars); errors from a bootstrap
over state points and their error bars. Table I values are Hatano's (N = 1000; effective exponents).</p>
<h2>Exponents</h2>
<table><tr><th>observable</th><th>model</th><th>a</th><th>a, Table I</th><th>b</th><th>b, Table I</th>
<th>y<sub>γ</sub> = a/b</th><th>β = b − a</th><th>φ<sub>J</sub></th><th>quality</th><th>points</th></tr>
{table_rows}</table>
<ul>{bagnold}</ul>
{"<h3>Not collapsed</h3><ul>" + problems + "</ul>" if problems else ""}
<h2>Figures</h2>
{"".join(sections)}
<h2>Run metadata</h2><table>{meta_rows}</table>
</body></html>
"""
    target = out_dir / "report.html"
    with io.atomic_path(target) as temporary:
        temporary.write_text(page)
    return target

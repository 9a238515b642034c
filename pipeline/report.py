"""An HTML report per study, built from what a study run wrote into its output folder.

:func:`write_report` reads ``results/<study>/`` as any run leaves it (paper study or study file)
and writes ``results/<study>/report.html``; :func:`write_index` writes ``results/index.html``
linking every study folder that holds a report. Nothing in a study's code changes for it: the
report knows a run only by its files.

- ``*.compare.csv`` (:func:`stats.tables.compare_to_reference`): the agreement summary, one line per
  output, counting only ``role == "predicted"`` rows (:func:`stats.tables.agreement_summary`), and
  each table with the published value beside the regenerated one, misses highlighted, the note;
- ``findings.csv`` (``statement, holds, evidence``);
- every ``*.png`` (embedded as base64, so the page is one file that opens with no server or network);
- ``seed_agreement.csv`` / ``seed_spread.csv``: the seed spread; ``power.csv`` (+ ``power.json``):
  the power analysis (:mod:`pipeline.power`);
- provenance: git commit and dirty flag (from a checkout; else the package version), package
  versions, the seed and every recording's sha256 (``provenance.json`` of the paper studies; for a
  study file the recordings it read, hashed here), and every parameter of
  ``data/params/<study>/*.toml`` with its unit, source and role (``calibrated`` / ``fitted`` marked).

A study of a lab's own recordings has no compare files: its report shows its tables without
published columns. The page is rendered with jinja2 from ``pipeline/templates/report.html.j2``
(package data); a little plain JavaScript sorts and filters its tables.
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
import platform
import re
import subprocess
from importlib import metadata
from pathlib import Path

import jinja2
import numpy as np
import pandas as pd

from pipeline import __version__
from rehab_core.atomic import write_text_atomic
from rehab_core.errors import StudyError
from rehab_core.params import ROLES, flatten_entries, load_toml, params_dir, reference_dir
from stats.tables import agreement_summary

__all__ = ["REPORT_NAME", "INDEX_NAME", "PACKAGES", "collect_report", "render_report", "write_report",
           "write_index", "parameter_rows", "unit_of", "git_state", "package_versions", "agreement_rows"]

REPORT_NAME = "report.html"
INDEX_NAME = "index.html"
#: Packages whose versions the provenance lists (distribution names).
PACKAGES = ("rehab-pipeline", "numpy", "scipy", "pandas", "matplotlib", "statsmodels", "numba", "dask",
            "pyarrow", "mcap", "rosbags", "jinja2")
#: Agreement fraction (predictions) at or above which a line is green, resp. amber; below: red.
GOOD, FAIR = 0.9, 0.6
#: Data tables up to this many rows are shown in the page; longer ones are linked.
MAX_INLINE_ROWS = 60
#: Files that have their own section (not listed as data tables).
SPECIAL = {"findings", "seed_agreement", "seed_spread", "power", "power_nulls", "metrics"}
SEED_FILES = ("seed_agreement", "seed_spread")

# Units spelt in key names (``stiffness_n_m_per_rad``), longest suffix first.
_UNIT_SUFFIXES = (
    ("_n_m_s_per_rad", "N m s/rad"), ("_n_m_per_rad", "N m/rad"), ("_n_m_s2_per_rad", "N m s²/rad"),
    ("_kg_m2", "kg m²"), ("_n_per_m2_s", "N/(m² s)"), ("_n_s_per_m", "N s/m"), ("_n_per_m", "N/m"),
    ("_m_s2", "m/s²"), ("_rad_s2", "rad/s²"), ("_rad_s", "rad/s"), ("_m_s", "m/s"), ("_n_m", "N m"),
    ("_per_s", "1/s"), ("_per_rad", "1/rad"), ("_hz", "Hz"), ("_ns", "ns"), ("_ms", "ms"), ("_s", "s"),
    ("_kg", "kg"), ("_mv", "mV"), ("_mm", "mm"), ("_m", "m"), ("_rad", "rad"), ("_deg", "deg"), ("_n", "N"),
    ("_pct", "%"), ("_percent", "%"), ("_fraction", "1"), ("_cv", "1"),
)


# ------------------------------------------------------------------------------------ formatting

def _cell(value) -> str:
    """A table cell as text: floats to 4 significant digits, booleans yes/no, NaN blank."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (float, np.floating)):
        if math.isnan(value):
            return ""
        if value != 0 and (abs(value) < 1e-3 or abs(value) >= 1e6):
            return f"{value:.3g}"
        return f"{value:.4g}"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return str(value)


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _table(frame: pd.DataFrame, *, classes=None) -> dict:
    """A frame as ``{columns, rows: [{cells: [{text, num}], cls}]}`` for the template."""
    rows = []
    for i, rec in enumerate(frame.itertuples(index=False)):
        cells = [{"text": _cell(v), "num": _is_number(v)} for v in rec]
        rows.append({"cells": cells, "cls": classes[i] if classes is not None else ""})
    return {"columns": [str(c) for c in frame.columns], "rows": rows}


def _truthy(value) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ("true", "1", "yes")
    return bool(value) if value == value else False  # NaN -> False


def _md_caption(path: Path) -> tuple[str, list[str]]:
    """Caption and notes of a table written by :func:`stats.tables.write_table` (its ``.md``)."""
    if not path.exists():
        return "", []
    caption, notes = "", []
    for line in path.read_text(errors="replace").splitlines():
        s = line.strip()
        if not s or s.startswith("|"):
            continue
        s = re.sub(r"^\*\*(.*)\*\*$", r"\1", s)
        if not caption:
            caption = s
        else:
            notes.append(s)
    return caption, notes


# ------------------------------------------------------------------------------------ agreement

def _natural(path: Path) -> list:
    """Sort key: ``fig7`` before ``fig10``."""
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name)]


def _compares(out_dir: Path) -> list[Path]:
    return sorted(Path(out_dir).glob("*.compare.csv"), key=_natural)


def _agreement_class(k: int, n: int) -> str:
    if n == 0:
        return "none"
    f = k / n
    return "good" if f >= GOOD else ("fair" if f >= FAIR else "poor")


def agreement_rows(out_dir: str | Path) -> list[dict]:
    """One row per ``*.compare.csv``: counts over predictions, the other roles apart, the summary line."""
    rows = []
    for path in _compares(Path(out_dir)):
        name = path.name[: -len(".compare.csv")]
        cmp = pd.read_csv(path)
        agree = cmp["agree"].map(_truthy) if "agree" in cmp.columns else pd.Series(False, index=cmp.index)
        role = cmp["role"].fillna("predicted") if "role" in cmp.columns else pd.Series("predicted", index=cmp.index)
        cmp = cmp.assign(agree=agree, role=role)
        pred = role == "predicted"
        k, n = int(agree[pred].sum()), int(pred.sum())
        others = [f"{int(agree[role == r].sum())}/{int((role == r).sum())} {r}"
                  for r in sorted(set(role[~pred]))]
        rows.append({"name": name, "agree": k, "n": n, "percent": (100.0 * k / n) if n else None,
                     "others": ", ".join(others), "line": agreement_summary(cmp, name), "cls": _agreement_class(k, n)})
    return rows


_BOUND = re.compile(r"published is a bound: ([<>]=?\s*[-+0-9.eE]+)")


def _compare_section(path: Path) -> dict:
    """A compare file as shown: keys, published (bounds as printed), regenerated, agree, the rest."""
    name = path.name[: -len(".compare.csv")]
    cmp = pd.read_csv(path, keep_default_na=False, na_values=[""])
    cols = list(cmp.columns)
    keys = cols[: cols.index("regenerated")] if "regenerated" in cols else []
    lead = [c for c in ("published", "regenerated", "agree") if c in cols]
    tail = [c for c in ("role", "note", "source") if c in cols]
    cmp = cmp[keys + lead + [c for c in cols if c not in keys + lead + tail] + tail]
    agree = cmp["agree"].map(_truthy) if "agree" in cmp.columns else pd.Series(True, index=cmp.index)
    role = cmp["role"].fillna("predicted") if "role" in cmp.columns else pd.Series("predicted", index=cmp.index)
    classes = [("miss" if not a else "hit") + ("" if r == "predicted" else " not-predicted")
               for a, r in zip(agree, role)]
    notes_col = (cmp["note"].map(lambda v: "" if pd.isna(v) else str(v)) if "note" in cmp.columns
                 else pd.Series("", index=cmp.index))
    if "published" in cmp.columns:  # a bound is shown as the paper prints it ("<0.001"), not as its number
        bounds = [m.group(1).replace(" ", "") if m else None for m in map(_BOUND.search, notes_col)]
        cmp = cmp.assign(published=[b if b else v for b, v in zip(bounds, cmp["published"])])
    caption, notes = _md_caption(path.with_name(f"{name}.md"))
    # notes every row carries are said once above the table; the note cell keeps what is particular
    parts = [[f.strip() for f in n.split(";") if f.strip() and not _BOUND.search(f)] for n in notes_col]
    common = set.intersection(*map(set, parts)) if parts else set()
    fragments = [f for f in dict.fromkeys(f for p in parts for f in p) if f in common]
    if "note" in cmp.columns:
        rest = ["; ".join(f for f in p if f not in common) for p in parts]
        cmp = cmp.assign(note=rest) if any(rest) else cmp.drop(columns="note")
    return {"name": name, "file": path.name, "caption": caption, "notes": notes, "row_notes": fragments,
            "n_miss": int((~agree & (role == "predicted")).sum()), "table": _table(cmp, classes=classes)}


# ------------------------------------------------------------------------------------ sections

def _findings(out_dir: Path) -> list[dict]:
    path = out_dir / "findings.csv"
    if not path.exists():
        return []
    df = pd.read_csv(path, keep_default_na=False)
    return [{"statement": r.statement, "holds": _truthy(r.holds), "evidence": r.evidence} for r in df.itertuples()]


#: Screen pixels per PNG pixel: figures are drawn at 300 dpi for print; shown at about 135 dpi, a
#: single-column figure (3.5 in) is about 470 px wide, a page-wide one (7.16 in) about 970 px.
DISPLAY_SCALE = 0.45


def _png_width(data: bytes) -> int:
    """Width in pixels from a PNG's IHDR chunk (0 if not a PNG)."""
    return int.from_bytes(data[16:20], "big") if data[:8] == b"\x89PNG\r\n\x1a\n" else 0


def _figures(out_dir: Path) -> list[dict]:
    figs = []
    for png in sorted(out_dir.glob("*.png"), key=_natural):
        data = png.read_bytes()
        caption, notes = _md_caption(png.with_suffix(".md"))
        pdf = png.with_suffix(".pdf")
        figs.append({"name": png.stem, "caption": caption, "notes": notes[:1],
                     "src": "data:image/png;base64," + base64.b64encode(data).decode("ascii"),
                     "width": max(240, round(_png_width(data) * DISPLAY_SCALE)), "pdf": pdf.name if pdf.exists() else ""})
    return figs


def _data_tables(out_dir: Path) -> list[dict]:
    """The run's other CSV tables (small ones shown, long ones linked)."""
    out = []
    for path in sorted(out_dir.glob("*.csv"), key=_natural):
        stem = path.name[: -len(".csv")]
        if path.name.endswith(".compare.csv") or stem in SPECIAL or (out_dir / f"{stem}.compare.csv").exists():
            continue  # a compared table is shown with its published values
        df = pd.read_csv(path, keep_default_na=False, na_values=[""])
        caption, notes = _md_caption(path.with_suffix(".md"))
        entry = {"name": stem, "file": path.name, "caption": caption, "notes": notes, "n_rows": len(df),
                 "columns": list(map(str, df.columns))}
        entry["table"] = _table(df) if len(df) <= MAX_INLINE_ROWS else None
        out.append(entry)
    return out


def _seed_spread(out_dir: Path) -> list[dict]:
    out = []
    for stem in SEED_FILES:
        path = out_dir / f"{stem}.csv"
        if path.exists():
            caption, notes = _md_caption(path.with_suffix(".md"))
            out.append({"name": stem, "file": path.name, "caption": caption, "notes": notes,
                        "table": _table(pd.read_csv(path, keep_default_na=False, na_values=[""]))})
    return out


def _power(out_dir: Path, figures: list[dict]) -> dict | None:
    """The power analysis written by ``rehab power`` (:mod:`pipeline.power`), if any."""
    path = out_dir / "power.csv"
    if not path.exists():
        return None
    df = pd.read_csv(path, keep_default_na=False, na_values=[""])
    doc = json.loads((out_dir / "power.json").read_text()) if (out_dir / "power.json").exists() else {}
    sizes = sorted(df["n_subjects"].unique())
    kinds = df["kind"] if "kind" in df.columns else pd.Series("effect", index=df.index)
    wide = df.assign(kind=kinds).pivot_table(index=["kind", "effect"], columns="n_subjects", values="power",
                                             sort=False)
    target = float(doc.get("target_power", 0.8))
    rows = []
    for (kind, effect), vals in wide.iterrows():
        cells = [{"text": f"{v:.2f}", "cls": ("ok" if v >= target else "low") if kind == "effect"
                  else ("ok" if v <= 2 * float(doc.get("alpha", 0.05)) else "low")} for v in vals]
        rows.append({"kind": kind, "effect": effect, "cells": cells})
    figure = next((f for f in figures if f["name"] == "power"), None)
    nulls = None
    if (out_dir / "power_nulls.csv").exists():
        frame = pd.read_csv(out_dir / "power_nulls.csv", keep_default_na=False, na_values=[""])
        caption, notes = _md_caption(out_dir / "power_nulls.md")
        differs = ["miss" if "model property" in str(v) else "" for v in frame.get("verdict", [])]
        nulls = {"file": "power_nulls.csv", "caption": caption, "notes": notes, "table": _table(frame, classes=differs)}
    return {"file": path.name, "sizes": [int(s) for s in sizes], "rows": rows, "summary": doc.get("summary", []),
            "figure": figure, "nulls": nulls,
            "doc": {k: v for k, v in doc.items() if k not in ("summary", "effects")}}


# ------------------------------------------------------------------------------------ provenance

def git_state(path: str | Path | None = None) -> dict:
    """``{commit, dirty, branch}`` of the checkout holding ``path`` (default: this package), or {}."""
    where = Path(path) if path is not None else Path(__file__).resolve().parent.parent
    try:
        top = subprocess.run(["git", "-C", str(where), "rev-parse", "--show-toplevel"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        commit = subprocess.run(["git", "-C", top, "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        status = subprocess.run(["git", "-C", top, "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True, timeout=30, check=True).stdout
        branch = subprocess.run(["git", "-C", top, "rev-parse", "--abbrev-ref", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return {}
    return {"commit": commit, "dirty": bool(status.strip()), "branch": branch}


def package_versions(names=PACKAGES) -> list[dict]:
    """``[{name, version}]`` of the installed distributions (``"not installed"`` when absent), and Python."""
    out = [{"name": "python", "version": platform.python_version()}]
    for name in names:
        try:
            version = metadata.version(name)
        except metadata.PackageNotFoundError:
            version = "not installed"
        out.append({"name": name, "version": version})
    return out


def unit_of(key: str, entry: dict) -> str:
    """The entry's ``unit`` field, else the unit spelt at the end of its key (``torque_n_m`` -> ``N m``)."""
    if "unit" in entry:
        return str(entry["unit"])
    leaf = key.rsplit(".", 1)[-1].lower()
    for suffix, unit in _UNIT_SUFFIXES:
        if leaf.endswith(suffix):
            return unit
    return ""


def _value_text(entry: dict) -> str:
    if "value" in entry:
        v = entry["value"]
        if isinstance(v, list):
            return "[" + ", ".join(_cell(x) for x in v) + "]"
        return _cell(v)
    parts = [f"{k} {_cell(entry[k])}" for k in ("mean", "sd", "min", "max") if k in entry]
    return ", ".join(parts)


def parameter_rows(study: str) -> list[dict]:
    """Every entry of ``data/params/<study>/*.toml``: file, name, value, unit, role, source.

    An entry without a ``role`` whose source starts with a role's word ("paper Table 1", "chosen:
    ...") gets that role with ``inferred = True``; ``marked`` = calibrated or fitted.
    """
    folder = params_dir(study)
    rows = []
    for path in sorted(folder.glob("*.toml")) if folder.is_dir() else []:
        for key, entry in flatten_entries(load_toml(path)).items():
            role = str(entry.get("role", ""))
            source = str(entry.get("source", ""))
            first = re.split(r"[\s:(]", source.strip().lower(), maxsplit=1)[0] if source.strip() else ""
            inferred = not role and first in ROLES
            rows.append({"file": path.name, "name": key, "value": _value_text(entry), "unit": unit_of(key, entry),
                         "role": first if inferred else role, "inferred": inferred, "source": source,
                         "marked": role in ("calibrated", "fitted")})
    return rows


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _recording_rows(doc: dict) -> list[dict]:
    recs = doc.get("recordings", [])
    if isinstance(recs, dict):
        recs = [{"recording": k, "sha256": v} for k, v in recs.items()]
    rows = []
    for r in recs:
        r = dict(r)
        name = r.pop("recording", None) or r.pop("path", None) or r.pop("name", "")
        sha = r.pop("sha256", "")
        rows.append({"recording": str(name), "sha256": str(sha),
                     "about": ", ".join(f"{k} {v}" for k, v in sorted(r.items()))})
    return rows


def _study_file_recordings(out_dir: Path, recordings) -> list[dict]:
    """A study file's recordings: those given (paths, hashed here), else the ``source`` of metrics.csv."""
    rows = []
    if recordings is not None:
        for p in recordings:
            p = Path(p)
            rows.append({"recording": str(p), "sha256": _sha256(p) if p.is_file() else "(not a file: "
                         "a ROS 2 bag folder or missing)", "about": ""})
        return rows
    metrics = out_dir / "metrics.csv"
    if metrics.exists():
        df = pd.read_csv(metrics, usecols=lambda c: c in ("source", "subject", "condition"))
        if "source" in df.columns:
            for src, grp in df.groupby("source", sort=True):
                about = ", ".join(f"{c} {grp[c].iloc[0]}" for c in ("subject", "condition") if c in grp)
                rows.append({"recording": str(src), "sha256": "(not hashed: the recording was not at hand)",
                             "about": about})
    return rows


def _provenance(out_dir: Path, study_name: str, *, study=None, recordings=None, seed=None) -> dict:
    doc = {}
    path = out_dir / "provenance.json"
    if path.exists():
        try:
            doc = json.loads(path.read_text())
        except ValueError as err:
            raise StudyError(f"{path}: not valid JSON ({err})") from err
    recs = _recording_rows(doc) if doc.get("recordings") else _study_file_recordings(out_dir, recordings)
    seed = seed if seed is not None else doc.get("seed", doc.get("seeds"))
    git = git_state()
    study_file = None
    if study is not None and getattr(study, "path", None) is not None and Path(study.path).is_file():
        sp = Path(study.path)
        study_file = {"path": str(sp), "sha256": _sha256(sp), "text": sp.read_text(errors="replace")}
    extra = {k: v for k, v in doc.items() if k not in ("recordings", "seed", "seeds") and not isinstance(v, (dict, list))}
    return {"git": git, "version": __version__, "packages": package_versions(), "seed": seed,
            "recordings": recs, "parameters": parameter_rows(study_name) if study is None else [],
            "study_file": study_file,
            "facts": [{"name": k, "value": _cell(v)} for k, v in sorted(extra.items())],
            "settings": {k: json.dumps(v, sort_keys=True) for k, v in sorted(doc.items())
                         if isinstance(v, (dict, list)) and k != "recordings"}}


# ------------------------------------------------------------------------------------ the page

def _environment() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.PackageLoader("pipeline", "templates"),
                              autoescape=jinja2.select_autoescape(("html", "j2")), trim_blocks=True,
                              lstrip_blocks=True, undefined=jinja2.StrictUndefined)


def _title(study_name: str, study=None) -> tuple[str, str]:
    description = getattr(study, "description", "") if study is not None else ""
    ref = reference_dir(study_name)
    if not description and ref.is_dir():
        for csv in sorted(ref.glob("*.csv")):
            lines = [ln[1:].strip() for ln in csv.read_text(errors="replace").splitlines()[:3] if ln.startswith("#")]
            if lines:
                description = " ".join(lines)
                break
    return study_name, description


def collect_report(out_dir: str | Path, *, study=None, recordings=None, seed=None, name: str | None = None) -> dict:
    """Everything the report shows, read from ``out_dir`` (see the module docstring).

    Parameters
    ----------
    out_dir : path
        A study's output folder (``results/<study>``).
    study : pipeline.study.Study, optional
        The study file that was run (its text and sha256 go in the provenance).
    recordings : sequence of path, optional
        The recordings a study file read (hashed here); paper studies list theirs in provenance.json.
    seed : int, optional
        Overrides the seed of provenance.json.
    name : str, optional
        Study name (default: the folder's name); selects ``data/params/<name>``.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise StudyError(f"{out}: no such output folder to report on")
    study_name = name or (study.name if study is not None else out.name)
    title, description = _title(study_name, study)
    compares = [_compare_section(p) for p in _compares(out)]
    figures = _figures(out)
    power = _power(out, figures)
    return {"title": title, "description": description, "study": study_name,
            "agreement": agreement_rows(out), "has_published": bool(compares), "compares": compares,
            "findings": _findings(out), "tables": _data_tables(out), "seed_spread": _seed_spread(out),
            "power": power, "figures": [f for f in figures if not (power and f["name"] == "power")],
            "provenance": _provenance(out, study_name, study=study, recordings=recordings, seed=seed),
            "thresholds": {"good": GOOD, "fair": FAIR}}


def render_report(context: dict) -> str:
    """The report page (HTML text) of a :func:`collect_report` context."""
    return _environment().get_template("report.html.j2").render(**context)


def write_report(out_dir: str | Path, *, study=None, recordings=None, seed=None, name: str | None = None,
                 index: bool = True) -> Path:
    """Write ``out_dir/report.html`` (atomically) and, with ``index``, ``out_dir/../index.html``.

    Returns the report's path. See :func:`collect_report` for the parameters.
    """
    out = Path(out_dir)
    context = collect_report(out, study=study, recordings=recordings, seed=seed, name=name)
    path = write_text_atomic(out / REPORT_NAME, render_report(context))
    if index:  # the checkout's state, asked of git once per command (four git processes, issue 15)
        write_index(out.parent, git=context["provenance"]["git"])
    return path


def _index_entry(folder: Path) -> dict:
    rows = agreement_rows(folder)
    k, n = sum(r["agree"] for r in rows), sum(r["n"] for r in rows)
    findings = _findings(folder)
    return {"name": folder.name, "href": f"{folder.name}/{REPORT_NAME}", "agree": k, "n": n,
            "cls": _agreement_class(k, n), "n_outputs": len(rows),
            "findings_hold": sum(f["holds"] for f in findings), "n_findings": len(findings),
            "power": (folder / "power.csv").exists()}


def write_index(results_dir: str | Path, *, git: dict | None = None) -> Path:
    """Write ``results_dir/index.html`` linking every ``<study>/report.html`` under it (relative links).

    ``git``: the checkout's :func:`git_state`, when the caller has it already (default: asked here).
    """
    root = Path(results_dir)
    entries = [_index_entry(p.parent) for p in sorted(root.glob(f"*/{REPORT_NAME}"))]
    git = git_state() if git is None else git
    html = _environment().get_template("index.html.j2").render(studies=entries, git=git, version=__version__)
    return write_text_atomic(root / INDEX_NAME, html)

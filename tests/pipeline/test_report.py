"""The HTML study report (pipeline.report): what it reads, what it shows, and a real browser opening it.

A small fake study output folder is written here (compare files, findings, figures, provenance,
seed spread, power), as a run leaves it; the report is built from it and opened in headless
Chromium (tests/pipeline/browser.py), which must load every image with no console error and
show the expected agreement rows. Without a Chromium the browser test skips and says why.
"""

import hashlib
import json
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from figures.style import new_figure, save_figure
from pipeline.cli import main
from pipeline.report import (agreement_rows, collect_report, parameter_rows, unit_of, write_index,
                             write_report)
from stats.tables import compare_to_reference, mark_role, write_comparison, write_table
from synth.demo import write_demo_study
from tests.pipeline.browser import PAGE_FACTS, find_browser, inspect_page


def _compare(tmp: Path, name: str, regenerated, published, *, calibrated=()):
    reg = pd.DataFrame({"quantity": [f"q{i}" for i in range(len(regenerated))], "value": regenerated})
    ref = pd.DataFrame({"quantity": reg.quantity, "published": published,
                        "source": [f"Table 9, row {i}" for i in range(len(published))]})
    cmp = compare_to_reference(reg, ref, keys=["quantity"], rtol=0.05)
    cmp = mark_role(cmp, cmp.quantity.isin(calibrated), "calibrated")
    write_comparison(cmp, tmp / name)
    write_table(reg, tmp / name, formats=("csv", "md"), caption=f"{name.title()}. A table <with> a caption",
                notes=["A note about the table."])


def fake_study(tmp: Path, name: str = "elbow") -> Path:
    """A study output folder as a paper study's run leaves it."""
    out = tmp / "results" / name
    out.mkdir(parents=True)
    _compare(out, "table1", [1.0, 2.0, 3.0], ["1.0", "2.0", "<3.1"])                    # 3/3 agree, a bound
    _compare(out, "table2", [1.0, 5.0, 9.0, 4.0], [1.0, 2.0, 3.0, 1.0], calibrated=["q3"])  # 1/3 + a calibrated miss
    pd.DataFrame({"statement": ["A holds", "B <b>fails</b>"], "holds": [True, False],
                  "evidence": ["x = 1.00", "y = 2.00"]}).to_csv(out / "findings.csv", index=False)
    for stem in ("fig1", "fig2"):
        fig, ax = new_figure()
        ax.plot(np.arange(5), np.arange(5) ** 2)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("angle (rad)")
        save_figure(fig, out / stem)
    pd.DataFrame({"seed": [1, 2, "mean"], "clear_cut_agree": [0.8, 0.9, 0.85]}).to_csv(out / "seed_agreement.csv",
                                                                                         index=False)
    recs = [{"recording": f"S{i:02d}.mcap", "sha256": hashlib.sha256(bytes([i])).hexdigest(), "seed": 7}
            for i in range(3)]
    (out / "provenance.json").write_text(json.dumps({"seed": 7, "study": name, "recordings": recs,
                                                     "analysis": {"emg": {"lowpass_hz": 4.0}}}))
    pd.DataFrame({"n_subjects": [6, 14, 6, 14], "effect": ["e", "e", "z", "z"], "power": [0.5, 0.9, 0.05, 0.04],
                  "ci_low": 0.0, "ci_high": 1.0, "n_cohorts": 100, "kind": ["effect", "effect", "null_cell", "null_cell"]}
                 ).to_csv(out / "power.csv", index=False)
    (out / "power.json").write_text(json.dumps({"summary": ["Effects needing more than 14: none."], "alpha": 0.05}))
    pd.DataFrame({"effect": ["z"], "rate_max": [0.05], "share_a_above_b": [0.97], "sign_test_p": [1e-20],
                  "verdict": ["population differs (model property)"]}).to_csv(out / "power_nulls.csv", index=False)
    return out


def test_agreement_counts_predictions_only(tmp_path):
    out = fake_study(tmp_path)
    rows = {r["name"]: r for r in agreement_rows(out)}
    assert (rows["table1"]["agree"], rows["table1"]["n"], rows["table1"]["cls"]) == (3, 3, "good")
    assert (rows["table2"]["agree"], rows["table2"]["n"], rows["table2"]["cls"]) == (1, 3, "poor")
    assert rows["table2"]["others"] == "0/1 calibrated"
    assert "1/3 agree" in rows["table2"]["line"]


def test_report_is_self_contained_and_names_seed_commit_and_hashes(tmp_path):
    out = fake_study(tmp_path)
    html = write_report(out).read_text()
    imgs = re.findall(r'<img[^>]+src="([^"]+)"', html)
    assert len(imgs) == 2 and all(src.startswith("data:image/png;base64,") for src in imgs)
    assert not re.search(r'(src|href)="https?:', html)
    assert "seed" in html and "7" in html
    for i in range(3):
        assert hashlib.sha256(bytes([i])).hexdigest() in html
    assert "B &lt;b&gt;fails&lt;/b&gt;" in html  # text from the files is escaped
    assert "Table1. A table &lt;with&gt; a caption" in html
    assert 'class="miss' in html and "Effects needing more than 14" in html
    power = html[html.index('<section id="power">'):]
    assert 'id="power-nulls"' in power and "population differs (model property)" in power  # null cells in the section
    assert 'id="data-power_nulls"' not in html and "power_nulls.csv" in power
    assert "<td>&lt;3.1</td>" in html  # a published bound shown as printed
    assert html.index('id="cmp-table1"') < html.index('id="cmp-table2"')
    ctx = collect_report(out)
    if ctx["provenance"]["git"]:
        assert ctx["provenance"]["git"]["commit"] in html
    assert {p["name"] for p in ctx["provenance"]["packages"]} >= {"numpy", "scipy", "pandas", "python"}
    index = (out.parent / "index.html").read_text()
    assert 'href="elbow/report.html"' in index


def test_parameters_carry_unit_source_and_marked_roles():
    rows = parameter_rows("elbow")
    amp = [r for r in rows if r["name"] == "torque_tracking.amplitude_n_m"]
    assert amp and amp[0]["marked"] and amp[0]["role"] == "calibrated" and amp[0]["unit"] == "N m"
    assert all(r["source"] for r in rows)
    assert unit_of("stiffness_n_m_per_rad", {}) == "N m/rad"
    assert unit_of("damping_n_m_s_per_rad", {}) == "N m s/rad"
    assert unit_of("torque_loop_hz", {}) == "Hz"
    assert unit_of("ki_per_s", {}) == "1/s"
    assert unit_of("tau_s", {"unit": "ms"}) == "ms"
    assert unit_of("kp", {}) == ""


def test_index_links_only_folders_with_a_report(tmp_path):
    out = fake_study(tmp_path, "elbow")
    (tmp_path / "results" / "demo").mkdir()
    write_report(out, index=False)
    html = write_index(tmp_path / "results").read_text()
    assert 'href="elbow/report.html"' in html and "demo" not in html


def test_a_report_and_its_index_ask_git_once(tmp_path, monkeypatch):
    """write_report hands the git state of its provenance to the index instead of asking git again."""
    import pipeline.report as report

    calls = []
    state = {"commit": "c0ffee" * 6 + "0000", "dirty": True, "branch": "main"}
    monkeypatch.setattr(report, "git_state", lambda path=None: calls.append(path) or dict(state))
    write_report(fake_study(tmp_path, "elbow"))
    assert len(calls) == 1
    index = (tmp_path / "results" / "index.html").read_text()
    assert "c0ffeec0ffee" in index and "with uncommitted changes" in index


def test_study_file_report_has_no_published_columns_and_hashes_the_recordings(tmp_path):
    data = tmp_path / "sessions"
    write_demo_study(data, n_subjects=2, conditions=("A", "B", "C"), n_repetitions=2, repetition_s=2.0)
    study = tmp_path / "mini.toml"
    study.write_text(Path("pipeline/studies/example.toml").read_text().replace('name = "example"', 'name = "mini"'))
    out = tmp_path / "results" / "mini"
    assert main(["run", str(study), "--data-dir", str(data), "--out", str(out), "--no-progress"]) == 0
    html = (out / "report.html").read_text()
    assert "No published values to compare with" in html and "agreement-table" not in html
    for rec in sorted(data.glob("*.mcap")):
        assert hashlib.sha256(rec.read_bytes()).hexdigest() in html
    assert hashlib.sha256(study.read_bytes()).hexdigest() in html
    assert "Parameters (" not in html  # a lab's study: no paper parameters


def test_a_browser_renders_every_image_with_no_console_error(tmp_path):
    browser, reason = find_browser()
    if browser is None:
        print(f"skipped: {reason}")
        pytest.skip(reason)
    try:
        import websocket  # noqa: F401
    except ImportError:
        reason = "websocket-client is not installed (pip install -e '.[test]')"
        print(f"skipped: {reason}")
        pytest.skip(reason)
    out = fake_study(tmp_path)
    report = write_report(out)
    shot = tmp_path / "report.png"
    facts = inspect_page(report, shot, script=PAGE_FACTS, browser=browser)
    page = facts["value"]
    assert facts["errors"] == []
    assert len(page["images"]) == 2
    assert all(i["complete"] and i["width"] > 0 and not i["external"] for i in page["images"]), page["images"]
    assert [(r["output"], r["text"]) for r in page["agreement"]] == [("table1", "3/3"), ("table2", "1/3")]
    assert [r["cls"].split()[-1] for r in page["agreement"]] == ["good", "poor"]
    assert page["sections"] == ["agreement", "findings", "tables", "figures", "seeds", "power", "provenance"]
    assert page["scripts"] == [] and page["links"] == []
    assert shot.stat().st_size > 10_000 and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    keep = os.environ.get("REHAB_SCREENSHOT_DIR")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, Path(keep) / "fake_study_report.png")

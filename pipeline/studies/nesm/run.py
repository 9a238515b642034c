"""``rehab run nesm``: simulate if stale, analyse every recording through the engine, then write."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd

from figures import nesm as F
from figures.style import save_figure
from pipeline.engine import EngineOptions, analyse_recordings
from pipeline.studies import print_summary, warm_up_before_pool
from pipeline.studies.nesm import DEFAULT_SEED
from pipeline.studies.nesm.findings import findings
from pipeline.studies.nesm import results as R
from pipeline.studies.nesm.recordings import ensure_recordings, model_curves, recording_tasks
from rehab_core.atomic import write_text_atomic
from rehab_core.errors import StudyError
from rehab_core.params import read_param_table
from stats.tables import agreement_summary, write_comparison, write_table

DEFAULT_CACHE_DIR = "data/cache/nesm"


def compute(outcomes: dict, *, seed: int) -> dict:
    """Tables, comparisons, findings and figure inputs from the per-recording results."""
    seeds = {res.info.get("seed") for res in outcomes.values()}
    if seeds != {int(seed)}:
        raise StudyError(f"nesm study: recordings carry seeds {sorted(seeds, key=str)}, expected {seed}")
    curves, facts = model_curves()
    by = lambda proto: [res for (p, _), res in outcomes.items() if p == proto]  # noqa: E731
    overshoot, rise, mean_step = R.step_summary([r.frames["trace"] for r in by("step")])
    chirp = by("chirp")[0]
    ch_chirp = R.chirp_summary(chirp.frames["bode"], curves)
    imp_vals, imp_mean = R.impedance_summary([r.frames["bode"] for r in by("impedance")],
                                             [r.info["peak_near_2hz_n_m"] for r in by("impedance")], curves,
                                             [r.info["welch_2hz_db"] for r in by("impedance")])
    values = {"tracking_10pct_hz": facts["tracking_10pct_hz"], "impedance_10pct_hz": facts["impedance_10pct_hz"],
              "step_overshoot_pct": overshoot, "step_rise_time_s": rise, **ch_chirp, **imp_vals,
              "tracking_10pct_hz_full_model": facts["tracking_10pct_hz_full_model"],
              "impedance_10pct_hz_full_model": facts["impedance_10pct_hz_full_model"],
              "tracking_10pct_hz_relative": facts["tracking_10pct_hz_relative"],
              "impedance_10pct_hz_relative": facts["impedance_10pct_hz_relative"],
              "impedance_10pct_hz_vector": facts["impedance_10pct_hz_vector"],
              "impedance_10pct_hz_no_delay": facts["impedance_10pct_hz_no_delay"],
              "impedance_relative_agree_from_hz": facts["impedance_relative_agree_from_hz"],
              "impedance_2hz_model_db": facts["impedance_2hz_model_db"],
              "current_saturation_1nm_hz": facts["current_saturation_1nm_hz"],
              "current_1nm_10hz_a": facts["current_1nm_10hz_a"], "current_1nm_10hz_smooth_a": facts["current_1nm_10hz_smooth_a"],
              "driver_current_limit_a": facts["driver_current_limit_a"],
              "impedance_peak_current_2hz_a": float(np.median([r.info["peak_current_near_2hz_a"] for r in by("impedance")]))}
    table = R.characterisation_table(values)
    multi = [{**r.info, "peaks": r.frames["peaks"]} for r in by("multi")]
    fig9 = R.fig9_table(multi)
    paths = {}
    for r in by("multi"):
        if r.info["speed_bpm"] == 22:
            paths.setdefault(r.info["task"], {})[r.info["subject"]] = r.frames["path"]
    compares = {"characterisation": R.compare_characterisation(table), "fig9": R.compare_fig9(fig9)}
    fig8a_cmp = compares["characterisation"][compares["characterisation"].quantity.str.endswith("10pct_hz")]
    compares["fig8a"] = fig8a_cmp
    finds = findings(values, fig9, facts)
    prov = {"study": "nesm", "paper": "Pan et al. 2022, IEEE RA-L, doi:10.1109/LRA.2022.3183926", "seed": int(seed),
            "controllers": facts["units"],
            "parameters": {n: read_param_table("nesm", n) for n in ("actuators", "controller", "kinematics", "protocol")},
            "recordings": [{"recording": res.path, "sha256": res.sha256} for res in outcomes.values()]}
    return {"table": table, "fig9": fig9, "curves": curves, "facts": facts, "compares": compares, "findings": finds,
            "mean_step": mean_step, "chirp": chirp.frames, "imp_mean": imp_mean,
            "imp_trace": by("impedance")[0].frames["trace"], "paths": paths, "provenance": prov,
            "agreement": [agreement_summary(c, n) for n, c in compares.items()]}


def write_outputs(out_dir, c: dict) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    written += write_table(c["table"], out / "characterisation", caption="NESM-gamma eF/E characterisation (sec. III-A, III-B)")
    written += write_table(c["fig9"], out / "fig9", caption="Median peak parasitic torque (Fig. 9c)")
    write_text_atomic(out / "fig8a.csv", c["curves"].to_csv(index=False, lineterminator="\n"))
    for name, cmp in c["compares"].items():
        written.append(write_comparison(cmp, out / name))
    written += write_table(c["findings"], out / "findings", caption="The paper's statements")
    figs = {"fig8a": F.fig8a(c["curves"], c["facts"]), "fig8b": F.fig8b(c["mean_step"]), "fig8c": F.fig8c(c["chirp"]["trace"]),
            "fig8d": F.fig8d(c["chirp"]["bode"], c["curves"]), "fig8e": F.fig8e(c["imp_trace"]), "fig8f": F.fig8f(c["imp_mean"]),
            "fig9": F.fig9(c["fig9"], c["paths"])}
    for name, fig in figs.items():
        written += save_figure(fig, out / name)
    written.append(write_text_atomic(out / "provenance.json", json.dumps(c["provenance"], indent=1, sort_keys=True,
                                                                          default=str) + "\n"))
    return written


def run(out_dir: str | Path = "results/nesm", *, seed: int = DEFAULT_SEED, sessions_dir: str | Path = "data/sessions/nesm",
        options: EngineOptions = EngineOptions(jobs=2, cache_dir=DEFAULT_CACHE_DIR), simulate: bool = True,
        subjects: int = 5, repetitions: int = 12) -> dict:
    """Regenerate Fig. 8a-f, the characterisation table, Fig. 9 and the findings of the paper.

    Parameters
    ----------
    out_dir, sessions_dir : path
    seed : int
    options : EngineOptions
    simulate : bool
        False: fail (StudyError) when the recordings are missing or stale.
    subjects, repetitions : int
        Cohort size (5, 12 in the paper; smaller for tests).
    """
    if options.cache_dir is None:
        options = dataclasses.replace(options, cache_dir=DEFAULT_CACHE_DIR)
    simulated = ensure_recordings(sessions_dir, seed=seed, subjects=subjects, repetitions=repetitions, simulate=simulate,
                                  progress=options.progress)
    tasks = recording_tasks(sessions_dir, cache_dir=options.cache_dir, subjects=subjects)
    warm_up_before_pool(options, len(tasks))
    results = analyse_recordings(list(tasks.values()), options=options, desc="nesm")
    computed = compute(dict(zip(tasks, results)), seed=seed)
    outputs = write_outputs(out_dir, computed)
    print_summary(computed["agreement"], computed["findings"], progress=options.progress)
    return {"study": "nesm", "seed": int(seed), "simulated": simulated, "out_dir": str(out_dir),
            "outputs": [str(p) for p in outputs], "agreement": computed["agreement"],
            "findings": computed["findings"].to_dict("records"), "characterisation": computed["table"].to_dict("records")}


__all__ = ["run", "compute", "write_outputs", "DEFAULT_CACHE_DIR"]
_ = pd  # tables are DataFrames throughout

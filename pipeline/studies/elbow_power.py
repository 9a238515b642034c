"""``rehab power elbow``: how many subjects the elbow study needs to detect the paper's effects.

A population of subjects is simulated once, drawn as the study's subjects are (subjects
``1..N`` of a study with the power seed: :func:`pipeline.studies.elbow.recordings.population_outcomes`, through the
engine and its cache), and reduced as the study reduces them (EMG normalised per subject,
per-subject medians over the repetitions: :func:`pipeline.studies.elbow.results.modality_frames`,
:func:`pipeline.studies.elbow.results.per_subject`). Cohorts of each candidate size are drawn from it and the study's
statistics run on each (Friedman over the seven modalities and the Siegel-Castellan pairwise rank-mean z,
unadjusted p, as :func:`pipeline.studies.elbow.results.friedman_posthoc` / :func:`pipeline.studies.elbow.results.iemg_posthoc`;
:data:`pipeline.power.FRIEDMAN_DUNN`).

The effects are the paper's (:func:`paper_effects`): every Table 3 / 4 cell printed significant
(p < 0.05), the four iEMG Friedman tests and the tracking-RMSE Friedman test (p < 0.0001), and
Passive against each other modality in tracking RMSE (p < 0.01, sec. 5.2.1). The null cells are
the Table 3 / 4 cells printed p > 0.2 (the "clear-cut" nulls of the seed agreement).

Cost (CPU time, measured on the 2-core machine this was built on): one subject, seven
15-repetition blocks simulated in memory and analysed, about 1.9 s (the simulation about 55 %, the
analysis the rest); the statistics of all 6 x 500 cohorts at once 0.1 s (ranks once per
population, cohorts as index arrays: :class:`pipeline.power.CohortTest`). The default population
of :data:`DEFAULT_POPULATION` subjects is about 190 s of CPU, about 100 s on 2 cores, plus a few
seconds of start-up and tables; ``--population`` raises it (cached per subject, so a larger
population only simulates the new subjects).

What the null cells show (``power_nulls.csv`` and the report's power section give the numbers of
each run): the simulated subjects rank the seven modalities nearly alike. In most of the paper's
clear-cut null cells (printed p > 0.2) nearly every simulated subject has the same sign of the
difference, so the mean-rank difference is nearly the same in every cohort, the rank-mean z grows like
sqrt(n) and the cell turns significant once n passes a threshold: some cells by n = 14, others
only beyond the largest size. The paper's subjects, with p > 0.2 at n = 14, disagreed about these
pairs. This is a property of the elbow simulator (:mod:`synth.elbow`), reported, not tuned
away; the power of the paper's significant effects is likely optimistic for the same reason.

The cells that fire, and what in the model makes them differ (population seed 1414, 100 subjects;
mean false-positive rate over the 21 cells at n = 6 / 8 / 10 / 14 / 20 / 30: 0.023 / 0.043 / 0.062 /
0.090 / 0.144 / 0.227 with a per-block factor on what each electrode records (CV 10 %,
:func:`synth.elbow.emg.block_electrode_factors`); 0.023 / 0.039 / 0.057 / 0.083 / 0.128 / 0.226
without it (main d676c53, after the drivetrain rounds); on a second population (``--seed 1515``)
0.012 / 0.025 / 0.033 / 0.049 / 0.089 / 0.173 with it and 0.017 / 0.029 / 0.042 / 0.066 / 0.107 /
0.184 without, so one population's rates at n = 20-30 move by more than the factor does; 0.028 / 0.049 / 0.068 / 0.096 / 0.136 / 0.229
with per-subject EMG crosstalk, a per-subject share of the co-contraction in the sampled muscle and
the Passive person's involuntary stretch reflex, before the drivetrain rounds; 0.024 / 0.047 / 0.078 /
0.122 / 0.169 / 0.253 before those three, with co-contraction learned from the size of the tracking
error (Franklin et al. 2008) and the timing habit's phase correction; 0.028 / 0.052 / 0.077 / 0.118 /
0.160 / 0.238 with the co-contraction alone; before both 0.041 / 0.065 / 0.106 / 0.158 / 0.225 /
0.332; docs/elbow_human.md gives the measurements; the run's own rates are in power_nulls.csv). The
block factor lets subjects disagree about small differences (biceps extension T vs C: 86 -> 75 % of
subjects T above C, rate at n = 30 0.22 -> 0.03; R vs T 17 -> 24 %, 0.66 -> 0.25) but not about a
factor of 1.5 in the torque asked, and it reorders the cells near the threshold both ways, so the
mean rate over the two populations is about as before (n = 30: 0.205 -> 0.200). The shares below
are population 1414's:

- biceps, extension, R vs T (24 % of subjects R above T): R's damper (Kd = 3.5 N m s/rad on the
  absolute velocity, Table 2) carries part of the arm while it is lowered, so the biceps brakes less
  than in T; the paper's subjects kept their biceps active in R.
- biceps flexion and triceps extension, W vs C+W (4 % and 18 % W above C+W), and biceps extension
  (22 %): the two share the 75 % weight counterbalance, and C+W adds a spring and an
  absolute-velocity damper (Kd = 2, about 0.8 N m at the flexion's mean speed) that resist the
  movement of a person on the displayed timing; W is the lightest load of the active modes. A person
  who lags the display lets the spring carry the damper (the effort-error trade-off, Emken et al.
  2007); modelled and measured, it left C+W's flexion biceps 12 % lower for 4.5 instead of 3.2 deg of
  C+W tracking error (median, seed 2021), so that Passive no longer differed from C+W in Fig. 10, and
  was dropped.
- biceps extension, C+W vs P (83 %): the relaxed person's biceps against that of a person who
  co-contracts. W vs P there (70 %) does not fire: the stretch reflex of a Passive person who
  still "helps" the robot keeps their biceps active while the robot lowers the arm (it was 91 %,
  with no reflex in Passive).
- triceps extension, Ch vs W (88 %): Ch's biceps works against twice the arm's weight, and the
  co-activation with the net torque (``cocontraction_per_net_torque``) follows it. Triceps flexion,
  Ch vs R (75 %, rate 0.46 at n = 30): the same co-activation against R's damper. The triceps in
  flexion of C+W, C, W and T do not differ (44-56 %): the co-contraction learned from the error
  follows the accuracy the robot leaves the person, not only the load.

This module sits beside the study packages, not in :mod:`pipeline.studies.elbow`: every paper's
package has the same modules, and only the elbow and Rehab-Exos studies have a power analysis so
far (:mod:`pipeline.studies.rehab_exos_power`; when each has one, it becomes a ``power`` module of
every package).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from pipeline.engine import EngineOptions
from pipeline.power import DEFAULT_SIZES, FRIEDMAN_DUNN, NULL_CELL, Effect, estimate_power, write_power
from pipeline.power import power_summary as generic_summary
from pipeline.studies.elbow import MODALITIES, MUSCLES, PHASES, REFERENCE_DIR
from pipeline.studies.elbow.recordings import population_outcomes
from pipeline.studies.elbow.results import ALPHA, CLEAR_CUT, modality_frames, per_subject, read_posthoc_reference
from rehab_core.reference import read_reference
from stats.tables import parse_published

__all__ = ["DEFAULT_POWER_SEED", "DEFAULT_POPULATION", "DEFAULT_COHORTS", "PAPER_N", "paper_effects",
           "population_tables", "power_summary", "run_power"]

#: Seed of the power population (not a seed of the study's cohorts: an independent population).
DEFAULT_POWER_SEED = 1414
#: Subjects simulated by default (about 75 s on 2 cores); ``--population`` raises it.
DEFAULT_POPULATION = 100
#: Cohorts drawn per size (Wilson 95 % interval half-width at most 0.044).
DEFAULT_COHORTS = 500
#: The paper's cohort (sec. 5.2).
PAPER_N = 14
TARGET_POWER = 0.8
#: Which cells are the paper's nulls (:func:`paper_effects`).
NULL_RULE = f"the paper's clear-cut nulls, printed p > {CLEAR_CUT[1]}"
DEFAULT_CACHE_DIR = "data/cache/elbow"


def _outcome(muscle: str, phase: str) -> str:
    return f"iEMG {muscle} {phase}"


TRACKING = "tracking RMSE"


def paper_effects() -> list[Effect]:
    """The paper's significant effects and clear-cut null cells (see the module docstring)."""
    effects, nulls = [], []
    ref = read_posthoc_reference()
    for r in ref.itertuples():
        pub = parse_published(r.published)
        significant = pub.value < ALPHA if pub.relation == "=" else pub.value <= ALPHA
        where = f"Table {3 if r.phase == 'flexion' else 4}, {r.muscle.title()} block, row {r.a}, column {r.b}"
        e = dict(outcome=_outcome(r.muscle, r.phase), comparison=(r.a, r.b), published=str(r.published), source=where)
        if significant:
            effects.append(Effect(f"iEMG {r.muscle} {r.phase}: {r.a} vs {r.b}", kind="effect", **e))
        elif pub.relation == "=" and pub.value > CLEAR_CUT[1]:
            nulls.append(Effect(f"iEMG {r.muscle} {r.phase}: {r.a} vs {r.b}", kind=NULL_CELL, **e))
    scalars = read_reference(REFERENCE_DIR / "results.csv", keys=["quantity", "condition"]).set_index(["quantity", "condition"])
    omnibus = []
    for phase in PHASES:
        for muscle in MUSCLES:
            row = scalars.loc[("friedman_p", f"iemg {muscle} {phase}")]
            omnibus.append(Effect(f"iEMG {muscle} {phase}: Friedman", _outcome(muscle, phase), None,
                                  published=str(row.published), source=str(row.source)))
    row = scalars.loc[("friedman_p", "tracking_rmse")]
    omnibus.append(Effect(f"{TRACKING}: Friedman", TRACKING, None, published=str(row.published), source=str(row.source)))
    row = scalars.loc[("posthoc_p_max", "tracking_rmse P vs each other modality")]
    tracking = [Effect(f"{TRACKING}: {m} vs P", TRACKING, (m, "P"), published=str(row.published), source=str(row.source))
                for m in MODALITIES if m != "P"]
    return omnibus + tracking + effects + nulls


def population_tables(outcomes: list) -> dict[str, pd.DataFrame]:
    """Per outcome a table subjects x modalities of per-subject medians (iEMG normalised, tracking RMSE)."""
    fr = modality_frames(outcomes, profiles=False)
    ie = per_subject(fr["iemg"], "iemg_s", ["phase", "muscle"])
    tables = {}
    for phase in PHASES:
        for muscle in MUSCLES:
            sel = ie[(ie["phase"] == phase) & (ie["muscle"] == muscle)]
            tables[_outcome(muscle, phase)] = sel.pivot(index="subject", columns="modality", values="iemg_s")[list(MODALITIES)]
    track = per_subject(fr["tracking"], "rmse_deg", [])
    tables[TRACKING] = track.pivot(index="subject", columns="modality", values="rmse_deg")[list(MODALITIES)]
    subjects = sorted(tables[TRACKING].index)
    return {k: v.loc[subjects] for k, v in tables.items()}


def power_summary(power: pd.DataFrame, *, paper_n: int = PAPER_N, target: float = TARGET_POWER,
                  alpha: float = ALPHA) -> list[str]:
    """:func:`pipeline.power.power_summary` with the elbow study's null rule (the clear-cut nulls)."""
    return generic_summary(power, paper_n=paper_n, target=target, alpha=alpha, null_rule=NULL_RULE)


def _with_cache(options: EngineOptions) -> EngineOptions:
    return options if options.cache_dir is not None else replace(options, cache_dir=DEFAULT_CACHE_DIR)


def run_power(out_dir: str | Path = "results/elbow", *, options: EngineOptions = EngineOptions(jobs=2),
              seed: int = DEFAULT_POWER_SEED, population: int = DEFAULT_POPULATION, sizes=DEFAULT_SIZES,
              n_cohorts: int = DEFAULT_COHORTS, cohort_seed: int | None = None, n_repetitions: int = 15,
              alpha: float = ALPHA, target: float = TARGET_POWER) -> dict:
    """Simulate the population, estimate the power of each effect per size, write the outputs.

    Writes ``out_dir/power.{csv,md}`` (:data:`pipeline.power.POWER_COLUMNS`), ``power_needed.{csv,md}``,
    ``power.{png,pdf}`` and ``power.json`` (seeds, sizes, the summary sentences).

    Parameters
    ----------
    seed : int
        Seed of the population (subjects ``1..population`` of a study with this seed).
    population : int
        Subjects simulated.
    sizes : sequence of int
        Cohort sizes.
    n_cohorts : int
        Cohorts per size.
    cohort_seed : int, optional
        Seed of the Generator drawing the cohorts (default: ``seed``).
    """
    t0 = time.perf_counter()
    options = _with_cache(options)
    cohort_seed = int(seed if cohort_seed is None else cohort_seed)
    outcomes, status = population_outcomes(seed, n_subjects=population, options=options, n_repetitions=n_repetitions)
    tables = population_tables(outcomes)
    effects = paper_effects()
    t1 = time.perf_counter()
    power = estimate_power(tables, effects, sizes=sizes, n_cohorts=n_cohorts, rng=np.random.default_rng(cohort_seed),
                           alpha=alpha, test=FRIEDMAN_DUNN, options=options, desc="elbow power")
    t2 = time.perf_counter()
    head = (f"Population: {population} simulated subjects (subjects 1-{population} of a study with seed {seed}, "
            f"{n_repetitions} repetitions per modality, drawn and analysed as the study's), {n_cohorts} cohorts per "
            f"size drawn without replacement (cohort seed {cohort_seed}); detection = p < {alpha} (Friedman, or "
            "the Siegel-Castellan rank-mean z's unadjusted pairwise p as the paper prints).")
    doc = {"study": "elbow", "seed": int(seed), "cohort_seed": cohort_seed, "population": int(population),
           "n_repetitions": int(n_repetitions), "sizes": [int(n) for n in sizes], "n_cohorts": int(n_cohorts),
           "alpha": alpha, "target_power": target, "paper_n_subjects": PAPER_N, "n_effects": len(effects),
           "test": FRIEDMAN_DUNN.name}
    written = write_power(out_dir, power, head=head, doc=doc, paper_n=PAPER_N, target=target, alpha=alpha,
                          null_rule=NULL_RULE, caption="elbow study's tests", population=tables)
    timing = {"population_s": t1 - t0, "cohorts_s": t2 - t1, "total_s": time.perf_counter() - t0,
              "subjects_computed": status["computed"], "subjects_cached": status["cached"]}
    if options.progress:
        print(f"power: population {timing['population_s']:.1f} s ({status['computed']} subjects simulated, "
              f"{status['cached']} from the cache), cohorts {timing['cohorts_s']:.1f} s")
    return {**written, "power": power, "timing": timing}

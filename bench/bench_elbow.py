"""Where the time of one cold elbow cohort goes, and how fast it is against two baselines.

One cohort of the modality protocol (``--subjects`` x 7 modalities x 15 repetitions x 8 s at 1 kHz;
default 14 subjects, as the paper) is simulated, written as MCAP recordings, read back and
analysed in this process (one core, nothing cached), as ``rehab run elbow-seeds`` does it (each
recording written to be analysed once and deleted), under :mod:`cProfile` with the process's CPU
time as its clock (:func:`time.process_time`: every thread of this process, and not the other
processes of a loaded machine). The profile's own time (``tottime``) of every function is
attributed to a stage by the module it is in (:data:`STAGES`), and each stage's share of the total
is printed, with:

* the simulation's real-time factor (simulated seconds per CPU second of simulating and writing
  the recordings) against a bare compiled plant in the same process: the elbow's actuation chain
  (:func:`synth.elbow.plant.plant_step`) with a 5 kHz torque PID and a 1 kHz impedance loop, no
  human, no recording (:func:`bare_plant`);
* the analysis throughput (channel values per CPU second of reading, decoding, filtering,
  segmenting and computing the metrics of every recording) against :func:`scipy.signal.sosfiltfilt`
  on as many values;
* the one-core start-up of ``rehab run elbow-seeds`` before its workers fork (interpreter, imports,
  warm-up block; :func:`start_up_cpu`), in a fresh process, with the garbage collector paused as the
  command line pauses it (:mod:`rehab_core.startup`) and, for comparison, running;
* the disk a recording takes per simulated second: kept (``rehab run elbow``: zstd chunks, CRCs,
  message indexes), transient (``elbow-seeds``: see :data:`synth.elbow.protocols.TRANSIENT_MCAP_OPTIONS`),
  and the same messages as a robot's recorder with compression off writes them (uncompressed chunks
  with CRCs and message indexes).

Both speeds are ratios against a baseline measured in the same run, never absolute times to pass
or fail. CPU seconds of a cohort divided by the cores available (2 here) estimate its time on an
idle machine; the wall time of a loaded one says little.

Usage: ``python bench/bench_elbow.py [--subjects N] [--seed S]`` (``make bench-elbow``).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
from numba import njit
from scipy.signal import butter, sosfiltfilt

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.engine import EngineOptions  # noqa: E402
from pipeline.studies.elbow.recordings import cohort_outcomes  # noqa: E402
from pipeline.studies.elbow.results import iemg_posthoc, modality_frames, per_subject  # noqa: E402
from synth.elbow.plant import device_constants, plant_step  # noqa: E402

#: Stage of a profiled function, by the first matching fragment of its file path or name (in order).
STAGES = (
    ("simulation kernel", ("synth/elbow/simulate.py:simulate_kernel", "numba", "llvmlite",
                           "synth/elbow/human.py", "synth/elbow/plant.py", "synth/elbow/controller.py")),
    ("simulation set-up (noise, EMG, subjects)", ("synth/",)),
    ("compression", ("zstandard", "compress", "lz4")),
    ("writing messages (serialisation, MCAP records)", ("pipeline/io/mcap_format.py:write", "pipeline/io/write.py",
                                                        "pipeline/io/messages.py", "pipeline/io/rosmsg.py")),
    ("file writing", ("method 'write'", "os.replace", "fsync", "atomic.py")),
    ("reading and decoding", ("pipeline/io/", "decompress")),
    ("filtering", ("pipeline/signal.py", "scipy/signal")),
    ("segmentation", ("pipeline/segment.py",)),
    ("metrics", ("pipeline/metrics.py", "pipeline/studies/elbow/analysis.py")),
    ("statistics", ("stats/", "scipy/stats")),
    ("tables and figures", ("figures/", "matplotlib", "stats/tables.py")),
    ("cache (Parquet entries) and engine", ("pipeline/cache.py", "pipeline/engine.py", "pyarrow", "parquet")),
    ("checksums and hashing", ("zlib.crc32", "_hashlib", "hashlib")),
    ("reading: helper threads (decompression, CRCs, decoding)", ("_thread.lock",)),
    ("data frames (pandas)", ("pandas/",)),
    ("numpy", ("numpy/", "numpy.")),
)


def stage_of(key: tuple[str, int, str]) -> str:
    """The stage of a profile entry ``(file, line, function)``."""
    text = f"{key[0]}:{key[2]}"
    for stage, fragments in STAGES:
        if any(f in text for f in fragments):
            return stage
    return "other"


def stage_times(stats: pstats.Stats) -> dict[str, float]:
    out: dict[str, float] = defaultdict(float)
    for key, (_, _, tottime, _, _) in stats.stats.items():
        out[stage_of(key)] += tottime
    return dict(out)


@njit(cache=True)
def _bare_loop(n_out, substeps, dt_s, ratio_inertia, gear_damping, coulomb, viscous, load_coefficient, stribeck,
               lc_stiffness, lc_damping, link_inertia, ks, kd, kp, ki):
    state = np.zeros(4)
    integral = 0.0
    trace = np.empty(n_out)
    for k in range(n_out):
        ref = 0.5 * np.sin(2.0 * np.pi * 0.125 * k * dt_s * substeps)
        tau_ref = ks * (ref - state[2]) - kd * state[3]  # 1 kHz impedance loop
        for _ in range(substeps):  # 5 kHz torque loop
            tau_lc = lc_stiffness * (state[0] - state[2]) + lc_damping * (state[1] - state[3])
            err = tau_ref - tau_lc
            integral += err * dt_s
            drive = kp * err + ki * integral + tau_ref
            # static/kinetic ratio 1 and no backlash: the bare plant of before issue 11's drivetrain
            plant_step(state, drive, 0.0, dt_s, ratio_inertia, gear_damping, coulomb, viscous, load_coefficient,
                       1.0, stribeck, lc_stiffness, lc_damping, 0.0, link_inertia, False)
        trace[k] = state[2]
    return trace


def bare_plant(seconds: float) -> float:
    """Real-time factor of the bare compiled plant (simulated s per CPU s), after a warm-up call."""
    dev = device_constants()
    args = (1000.0, 5, 1.0 / 5000.0, dev.gear_inertia_kg_m2, dev.gear_damping_n_m_s_per_rad, 0.6, 0.08,
            dev.load_coefficient, 0.005, 8000.0, 2.0, 0.05, 10.0, 2.0, 2.0, 20.0)
    _bare_loop(100, *args[1:])
    start = time.process_time()
    _bare_loop(int(seconds * 1000), *args[1:])
    return seconds / (time.process_time() - start)


def sosfiltfilt_rate(n_values: int) -> float:
    """Values per CPU second of a 3rd-order zero-phase Butterworth low-pass over ``n_values`` float64."""
    sos = butter(3, 20.0, fs=1000.0, output="sos")
    x = np.random.default_rng(0).standard_normal(n_values)
    start = time.process_time()
    sosfiltfilt(sos, x)
    return n_values / (time.process_time() - start)


def cumulative(stats: pstats.Stats, file_fragment: str, function: str) -> float:
    """CPU seconds spent in (and under) the profiled function ``function`` of a file whose path contains ``file_fragment``."""
    return sum(v[3] for k, v in stats.stats.items() if file_fragment in k[0] and k[2] == function)


def recording_bytes_per_s(seed: int, tmp: Path) -> dict[str, float]:
    """Bytes per simulated second of one modality block (subject 1's first) written three ways."""
    from pipeline.io.write import write_session
    from synth.elbow.protocols import subject_blocks, write_recording

    _, session, truth = next(subject_blocks(seed, 1, 15))
    seconds = session.n_samples / session.fs_hz
    sizes = {"kept": write_recording(session, truth, tmp / "kept.mcap").stat().st_size,
             "transient": write_recording(session, truth, tmp / "transient.mcap", with_truth=False).stat().st_size,
             "recorder": write_session(session, tmp / "plain.mcap", compression="").stat().st_size}
    return {k: v / seconds for k, v in sizes.items()}


#: What ``rehab run elbow-seeds`` does in its one process before forking its workers: start,
#: import the command line, the study and its recordings, and run the warm-up block.
START_UP = """
import sys, time
from rehab_core.startup import pause_collection
if sys.argv[1] == "paused":
    pause_collection()
from pipeline.cli import build_parser
build_parser()
import pipeline.report, pipeline.run
from pipeline.studies import run_paper_study
from pipeline.studies.elbow import recordings, run
recordings.warm_up()
print(time.process_time())
"""


def start_up_cpu(collector: str, rounds: int = 2) -> float:
    """CPU seconds of :data:`START_UP` in a fresh process (least of ``rounds``), the garbage collector
    ``"paused"`` (as ``rehab`` runs it) or ``"on"``."""
    return min(float(subprocess.run([sys.executable, "-c", START_UP, collector], capture_output=True, text=True,
                                    check=True, cwd=ROOT).stdout) for _ in range(rounds))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--subjects", type=int, default=14)
    parser.add_argument("--seed", type=int, default=4242)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-elbow-") as tmp:
        tmp = Path(tmp)
        options = EngineOptions(jobs=1, progress=False, cache_dir=str(tmp / "cache"))
        profile = cProfile.Profile(time.process_time)
        start, start_wall = time.process_time(), time.perf_counter()
        profile.enable()
        outcomes, status = cohort_outcomes(tmp / "sessions", seed=args.seed, options=options,
                                           protocols=("modalities",), n_subjects=args.subjects,
                                           keep_recordings=False)
        frames = modality_frames(outcomes)
        iemg_posthoc(per_subject(frames["iemg"], "iemg_s", ["phase", "muscle"]))
        profile.disable()
        total, total_wall = time.process_time() - start, time.perf_counter() - start_wall
        disk = recording_bytes_per_s(args.seed, tmp)
    stats = pstats.Stats(profile)
    stages = stage_times(stats)
    profiled = sum(stages.values())
    simulated_s = sum(o.info["n_samples"] / o.info["fs_hz"] for o in outcomes)
    n_samples = sum(o.info["n_samples"] for o in outcomes)
    n_values = n_samples * 7  # 7 channels per sample: angle, velocity, torque, reference, command, 2 EMG
    # each worker task simulates and writes (synth's run_task), then reads back and analyses every
    # recording it wrote (the engine's analyse_recording): the two parts of the same pass
    sim_cpu = cumulative(stats, "synth/elbow/protocols.py", "run_task")
    ana_cpu = cumulative(stats, "pipeline/engine.py", "analyse_recording")
    print(f"one cold elbow cohort: {args.subjects} subjects x 7 modalities, {len(outcomes)} recordings, "
          f"{simulated_s:.0f} s of 1 kHz data; {total:.1f} CPU s in one process (simulating + writing {sim_cpu:.1f} s, "
          f"reading + analysing {ana_cpu:.1f} s; {total_wall:.1f} s wall), under the profiler")
    print(f"{'stage (CPU time, profiled)':58s} {'cpu_s':>7s} {'share':>7s}")
    for stage, seconds in sorted(stages.items(), key=lambda kv: -kv[1]):
        print(f"{stage:58s} {seconds:7.2f} {100 * seconds / profiled:6.1f}%")
    bare = bare_plant(min(simulated_s, 600.0))
    rtf = simulated_s / sim_cpu if sim_cpu > 0 else float("nan")
    print(f"simulation real-time factor {rtf:.0f}x (simulated s per CPU s, writing included); "
          f"bare compiled plant {bare:.0f}x; ratio {rtf / bare:.3f}")
    filt = sosfiltfilt_rate(n_values)
    ana_rate = n_values / ana_cpu if ana_cpu > 0 else float("nan")
    print(f"analysis throughput {ana_rate / 1e6:.2f} M values/s (reading, decoding, filtering, segmentation, "
          f"metrics, caching; 7 channels x {n_samples} samples); sosfiltfilt {filt / 1e6:.1f} M values/s on as many "
          f"values; ratio {ana_rate / filt:.3f}")
    paused, on = start_up_cpu("paused"), start_up_cpu("on")
    print(f"one-core start-up before the workers fork (interpreter, imports, warm-up block): {paused:.2f} CPU s "
          f"with the garbage collector paused as `rehab` pauses it, {on:.2f} CPU s with it running")
    print(f"disk per simulated second: kept recording (zstd) {disk['kept'] / 1e3:.1f} kB, transient (elbow-seeds, "
          f"deleted once analysed) {disk['transient'] / 1e3:.1f} kB, a recorder with compression off "
          f"{disk['recorder'] / 1e3:.1f} kB")
    return 0


if __name__ == "__main__":
    sys.exit(main())

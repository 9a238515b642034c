"""The ``rehab`` command line.

Errors on bad input print ``error: <what and where>`` on stderr and exit with status 2; warnings
print ``warning: ...``; no traceback reaches the user for a :class:`~rehab_core.errors.RehabError`.

Messages go through the standard :mod:`logging` module (loggers ``pipeline.*``, ``stats.*``) to
stderr: by default warnings (and the one ``error:`` line); ``-v`` adds what the command is doing
(``info``), ``-vv`` debug detail (per-topic timing, executor), ``-q`` errors only. Progress bars (tqdm) are separate and stay
(``--no-progress`` turns them off). A command's results (summaries, ``wrote ...``) go to stdout.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import warnings
from pathlib import Path

from pipeline import __version__
from rehab_core.errors import RehabError, StudyError
from rehab_core.startup import pause_collection, resume_collection

#: ``rehab power STUDY``: the study's power analysis, ``module:function`` called as
#: ``function(out_dir, *, options, seed=, population=, sizes=, n_cohorts=, cohort_seed=) -> dict`` with
#: ``outputs`` (paths written) and ``summary`` (sentences); the generic part is :mod:`pipeline.power`.
POWER_STUDIES = {"elbow": "pipeline.studies.elbow_power:run_power",
                 "rehab_exos": "pipeline.studies.rehab_exos_power:run_power"}

log = logging.getLogger(__name__)
#: Loggers of the project whose messages the command line shows.
LOGGERS = ("pipeline", "stats", "synth", "figures", "rehab_core")

# The subcommands' modules are imported when a subcommand runs: `rehab info` starts in 1.6 s, while
# importing the study engine and statistics (scipy.stats, statsmodels) first takes 3.3 s (measured
# on a 2-core machine, `python -c "import pipeline.run"`).


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity where the platform has one), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - no sched_getaffinity (macOS, Windows)
        return max(1, os.cpu_count() or 1)


def _add_read_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--allow-truncated", action="store_true",
                        help="read the intact part of a truncated recording (with a warning)")
    parser.add_argument("--repair-timestamps", action="store_true",
                        help="sort out-of-order messages and drop duplicated stamps (with a warning)")
    parser.add_argument("--allow-nonfinite", action="store_true", help="keep NaN / Inf values (with a warning)")
    parser.add_argument("--rate-hz", type=float, default=None,
                        help="rate of the session's time grid (default: the profile's, else the fastest topic's)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rehab", description=(
        "Offline analysis of rehabilitation-robot recordings (MCAP, ROS 1 .bag, ROS 2 bag folders; C3D and "
        "CSV / TSV tables in)."))
    parser.add_argument("--version", action="version", version=f"rehab {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    info = sub.add_parser("info", help="topics, types, counts, rates, duration, gaps and problems of a recording",
                          description="Describe a recording: topics, message types, counts, rates, duration, "
                                      "gaps and problems (log time).")
    info.add_argument("path", help=".mcap file, .bag file, ROS 2 bag folder, .c3d file or .csv / .tsv table")
    info.add_argument("--json", action="store_true",
                      help="print one JSON object: messages, duration_s, topics [{name, type, count, rate_hz}]...")
    info.add_argument("--allow-truncated", action="store_true", help="describe the intact part of a truncated file")

    imp = sub.add_parser("import", help="a recording as Parquet + metadata JSON + quality report",
                         description="Import a recording into DIR: session.parquet, metadata.json, "
                                     "quality.json/.csv, events.csv.")
    imp.add_argument("path", help=".mcap file, .bag file, ROS 2 bag folder, .c3d file or .csv / .tsv table")
    imp.add_argument("--profile", help="recording profile (TOML); default: built-in / automatic mapping")
    imp.add_argument("--out", required=True, help="output folder (new, empty, or a previous import's)")
    imp.add_argument("--force", action="store_true",
                     help="write into an --out folder that holds other files (they are left alone)")
    _add_read_options(imp)

    conv = sub.add_parser("convert", help="a recording into another format (mcap, bag, rosbag2)",
                          description="Convert a recording: its session (channels, labels, metadata, as the "
                                      "profile maps them) is written in the target format, one message a sample, "
                                      "and every topic the profile does not map is carried over untouched where the "
                                      "target holds its encoding (MCAP: cdr and ros1; bag: ros1; rosbag2: cdr); a "
                                      "warning names any topic left out. --mapped-only writes the session alone.")
    conv.add_argument("path", help=".mcap file, .bag file, ROS 2 bag folder, .c3d file or .csv / .tsv table")
    conv.add_argument("--to", required=True, choices=["mcap", "bag", "rosbag2"], help="target format")
    conv.add_argument("--out", required=True, help="output file (mcap, bag) or folder (rosbag2); an existing file, "
                                                   "or a folder that is not a previous rosbag2 output, needs --force")
    conv.add_argument("--force", action="store_true",
                      help="replace an existing --out file or folder (atomically, once the new one is complete)")
    conv.add_argument("--storage", choices=["sqlite3", "mcap"], default="sqlite3",
                      help="storage of a rosbag2 output (default sqlite3)")
    conv.add_argument("--profile", help="recording profile (TOML) for the input")
    conv.add_argument("--mapped-only", action="store_true",
                      help="write only what the profile maps (the session), not the other topics")
    _add_read_options(conv)

    run = sub.add_parser("run", help="a study: every recording through processing and metrics, then its tests",
                         description="Run a study (a built-in name or a study TOML): import, processing, "
                                     "segmentation and metrics of every recording, then the study's statistics; "
                                     "writes metrics.csv and one table set per test into --out.")
    run.add_argument("study", metavar="STUDY", help="a paper's study (elbow, adaptive), a built-in study "
                                                    "(example) or the path of a study TOML file")
    run.add_argument("--out", default=None, metavar="DIR", help="output folder (default results/<study name>)")
    run.add_argument("--jobs", type=int, default=usable_cores(), metavar="N",
                     help=f"worker processes / Dask workers (default: the cores this process may use, {usable_cores()} here)")
    run.add_argument("--executor", choices=["local", "dask"], default="local",
                     help="local process pool (default) or a Dask distributed cluster")
    run.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="address of a running Dask scheduler (with --executor dask; default: a local cluster)")
    run.add_argument("--cache-dir", default=None, metavar="DIR",
                     help="cache of imported sessions and metrics (default: no cache)")
    run.add_argument("--data-dir", default=None, metavar="DIR",
                     help="folder the study's sessions glob is relative to (default: the study file's folder; "
                          "built-in studies: their data folder)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--seed", type=int, default=None, metavar="N",
                     help="paper studies (elbow, adaptive): seed of the simulated cohort (default: the study's "
                          "fixed seed)")
    run.add_argument("--seeds", default=None, metavar="N,N,...",
                     help="elbow-seeds: the cohorts' seeds, comma-separated (default: five fixed seeds)")

    power = sub.add_parser("power", help="how many subjects a study needs: power of its tests per cohort size",
                           description="Simulate a population of subjects once (drawn as the study's are), draw many "
                                       "cohorts of each size from it, run the study's statistics on each, and write "
                                       "power.csv, power_needed.csv, power.png/pdf and power.json into --out; the "
                                       "study's report gets a power section.")
    power.add_argument("study", metavar="STUDY", choices=sorted(POWER_STUDIES),
                       help=f"a paper's study with a power analysis ({', '.join(sorted(POWER_STUDIES))})")
    power.add_argument("--out", default=None, metavar="DIR", help="output folder (default results/<study>)")
    power.add_argument("--population", type=int, default=None, metavar="N",
                       help="subjects simulated (default: the study's, sized to run in about 2 minutes on 2 cores)")
    power.add_argument("--sizes", default=None, metavar="N,N,...",
                       help="cohort sizes (default: the study's; elbow 6,8,10,14,20,30, rehab_exos 3,4,6,8,10,20)")
    power.add_argument("--cohorts", type=int, default=None, metavar="N", help="cohorts drawn per size (default 500)")
    power.add_argument("--seed", type=int, default=None, metavar="N", help="seed of the simulated population")
    power.add_argument("--cohort-seed", type=int, default=None, metavar="N",
                       help="seed of the cohort draws (default: --seed)")
    power.add_argument("--jobs", type=int, default=2, metavar="N", help="worker processes / Dask workers (default 2)")
    power.add_argument("--executor", choices=["local", "dask"], default="local",
                       help="local process pool (default) or a Dask distributed cluster")
    power.add_argument("--scheduler", default=None, metavar="ADDRESS", help="address of a running Dask scheduler")
    power.add_argument("--cache-dir", default=None, metavar="DIR",
                       help="cache of the simulated subjects (default: the study's, data/cache/<study>)")
    power.add_argument("--no-progress", action="store_true", help="no progress bars")

    from stats import cli as stats_cli

    stats_cli.register(sub)
    _add_verbosity(parser)
    return parser


def _add_verbosity(parser: argparse.ArgumentParser) -> None:
    """``-v`` / ``-q`` on the parser and every subcommand (before or after the subcommand's name)."""
    parser.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS,
                        help="more messages on stderr: what is being done (-vv: debug detail)")
    parser.add_argument("-q", "--quiet", action="count", default=argparse.SUPPRESS,
                        help="fewer messages on stderr: errors only, no warnings")
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _add_verbosity(child)


def log_level(verbose: int, quiet: int) -> int:
    """The logging level for ``-v`` / ``-q`` counts: WARNING by default, INFO with -v, DEBUG with -vv,
    ERROR with -q."""
    steps = [logging.DEBUG, logging.INFO, logging.WARNING, logging.ERROR]
    return steps[max(0, min(len(steps) - 1, 2 - verbose + quiet))]


class _LineFormatter(logging.Formatter):
    """``warning: ...`` / ``error: ...`` as the command line always printed them; info without prefix."""

    def format(self, record: logging.LogRecord) -> str:
        text = record.getMessage()
        if record.levelno >= logging.WARNING:
            return f"{record.levelname.lower()}: {text}"
        return text if record.levelno >= logging.INFO else f"debug: {record.name}: {text}"


def configure_logging(level: int) -> logging.Handler:
    """One stderr handler on the project's loggers at ``level``; returns it (to remove it after)."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_LineFormatter())
    for name in LOGGERS:
        logger = logging.getLogger(name)
        logger.addHandler(handler)
        logger.setLevel(level)
        logger.propagate = False
    return handler


def _remove_logging(handler: logging.Handler) -> None:
    for name in LOGGERS:
        logging.getLogger(name).removeHandler(handler)


def _read(args):
    from pipeline.io.read import read_session

    log.info("reading %s", args.path)
    session = read_session(args.path, args.profile, rate_hz=args.rate_hz, allow_truncated=args.allow_truncated,
                           repair_timestamps=args.repair_timestamps, allow_nonfinite=args.allow_nonfinite)
    source = session.metadata.get("source") or {}
    log.debug("%s: format %s, profile %s, time source %s, reader %s", args.path, source.get("format"),
              source.get("profile"), source.get("time_source"), session.quality.reader)
    for topic in session.quality.topics:
        log.debug("%s: topic %s (%s): %d messages at %.4g Hz, %d gap(s)", args.path, topic.topic, topic.msgtype,
                  topic.count, topic.rate_hz, topic.gaps)
    return session


def run_info(args) -> int:
    from pipeline.io.info import describe_recording, format_description

    info = describe_recording(args.path, allow_truncated=args.allow_truncated)
    print(json.dumps(info, indent=2) if args.json else format_description(info))
    return 0


#: What ``rehab import`` writes into its --out folder.
IMPORT_FILES = frozenset({"session.parquet", "metadata.json", "quality.json", "quality.csv", "events.csv"})


def _refuse_dangerous(out: Path, args) -> None:
    """Never replace the current folder, one of its parents, the home folder or the input."""
    here, target = Path.cwd().resolve(), out.resolve()
    source = Path(args.path).resolve()
    if target == here or target in here.parents or target == Path.home().resolve() or target == source \
            or target in source.parents:
        raise RehabError(f"{out}: refusing to replace the current folder, one of its parents, the home folder or "
                         f"the input recording ({args.path}), even with --force")


def check_out_folder(out: Path, args, *, own: frozenset[str], kind: str) -> None:
    """``--out`` for a folder output: absent, empty, or holding only what a previous ``kind`` output
    holds (``own``, plus the ``.tmp-*`` leftovers of an interrupted write); anything else needs
    ``--force``. A file where the folder should be is an error."""
    if not out.exists():
        if out.parent.exists() and not out.parent.is_dir():
            raise RehabError(f"{out}: its parent {out.parent} is a file, not a folder")
        return
    if not out.is_dir():
        raise RehabError(f"{out}: is a file; --out wants a folder for the {kind}")
    _refuse_dangerous(out, args)
    others = sorted(p.name for p in out.iterdir() if p.name not in own and not p.name.startswith(".tmp-"))
    if others and not args.force:
        shown = ", ".join(others[:5]) + (f" and {len(others) - 5} more" if len(others) > 5 else "")
        raise RehabError(f"{out}: the folder holds files that are not a previous {kind} ({shown}); nothing was "
                         "written. Choose a new or empty folder, or pass --force")


def check_out_file(out: Path, args) -> None:
    """``--out`` for a file output: absent, or replaced only with ``--force``; never a folder."""
    if out.is_dir():
        raise RehabError(f"{out}: is a folder; --out wants a file name for --to {args.to}")
    if out.parent.exists() and not out.parent.is_dir():
        raise RehabError(f"{out}: its parent {out.parent} is a file, not a folder")
    if out.exists():
        if Path(args.path).resolve() == out.resolve():
            raise RehabError(f"{out}: is the input recording; refusing to overwrite it, even with --force")
        if not args.force:
            raise RehabError(f"{out}: exists; nothing was written. Pass --force to replace it")


def _is_rosbag2_output(out: Path) -> bool:
    """A folder a previous ``convert --to rosbag2`` wrote: metadata.yaml and ``<name>_0.db3|.mcap``."""
    files = {p.name for p in out.iterdir() if not p.name.startswith(".tmp-")}
    return "metadata.yaml" in files and files <= {"metadata.yaml", f"{out.name}_0.db3", f"{out.name}_0.mcap"}


def run_import(args) -> int:
    from pipeline.io.imported import write_imported

    check_out_folder(Path(args.out), args, own=IMPORT_FILES, kind="import")
    session = _read(args)
    paths = write_imported(session, args.out)
    print(f"{args.path}: {session.n_samples} samples at {session.fs_hz:g} Hz ({session.duration_s:.3f} s), "
          f"{len(session.channels)} channels, labels {sorted(session.labels)}")
    for problem in session.quality.problems:
        print(f"  problem: {problem}")
    print(f"wrote {', '.join(str(p) for p in paths)}")
    return 0


def run_convert(args) -> int:
    from pipeline.io.write import carry_topics, recording_topics, write_recording

    out = Path(args.out)
    if args.to == "rosbag2":
        if out.is_dir() and any(out.iterdir()) and not _is_rosbag2_output(out):
            check_out_folder(out, args, own=frozenset(), kind="rosbag2 bag folder")
            _refuse_dangerous(out, args)
        elif out.exists() and not out.is_dir():
            raise RehabError(f"{out}: is a file; --out wants a folder for --to rosbag2")
        elif out.is_dir():
            _refuse_dangerous(out, args)
    else:
        check_out_file(out, args)
    from pipeline.io.read import mapped_topics, read_recording

    log.info("reading %s", args.path)
    raw, profile, session = read_recording(args.path, args.profile, rate_hz=args.rate_hz,
                                           allow_truncated=args.allow_truncated,
                                           repair_timestamps=args.repair_timestamps,
                                           allow_nonfinite=args.allow_nonfinite)
    used = mapped_topics(raw, profile)
    unmapped = [] if args.mapped_only else [t for name, t in raw.topics.items() if name not in used]
    # an MCAP output keeps the input's encoding when all its topics share one (ros1 bag -> ros1 profile)
    encodings = {t.encoding for t in raw.topics.values()}
    encoding = encodings.pop() if len(encodings) == 1 and args.to == "mcap" else None
    topics, records = recording_topics(session, format=args.to, encoding=encoding)
    carried, left_out = carry_topics(unmapped, topics, format=args.to)
    for reason in left_out:
        log.warning("%s: %s", args.path, reason)
    out = write_recording(args.out, topics + carried, format=args.to, storage=args.storage, metadata=records)
    print(f"{args.path} -> {out} ({args.to}{'/' + args.storage if args.to == 'rosbag2' else ''}): "
          f"{session.n_samples} samples, {len(session.channels)} channels"
          + (f", {len(carried)} unmapped topic(s) carried untouched" if carried else ""))
    return 0


def _resolve_study(name: str, data_dir: str | None):
    from pipeline.studies import BUILTIN_STUDIES
    from pipeline.study import load_study

    path = Path(name)
    if path.suffix == ".toml" or path.exists():
        return load_study(path, base_dir=data_dir)
    if name in BUILTIN_STUDIES:
        study = BUILTIN_STUDIES[name]()
        if data_dir is not None:
            from dataclasses import replace

            study = replace(study, sessions=replace(study.sessions, base_dir=Path(data_dir)))
        return study
    raise StudyError(f"{name}: neither a study file nor a built-in study; built-in: {sorted(BUILTIN_STUDIES)}")


def _seeds(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        seeds = tuple(int(s) for s in text.split(","))
    except ValueError:
        raise StudyError(f"--seeds {text!r}: expected integers separated by commas, e.g. 3001,3002") from None
    if not seeds:
        raise StudyError("--seeds: give at least one seed")
    return seeds


def run_run(args) -> int:
    from pipeline.engine import EngineOptions
    from pipeline.report import write_report
    from pipeline.run import run_study
    from pipeline.studies import PAPER_STUDIES, run_paper_study

    options = EngineOptions(jobs=args.jobs, executor=args.executor, scheduler=args.scheduler,
                            cache_dir=args.cache_dir, progress=not args.no_progress)
    if args.study in PAPER_STUDIES:
        name = args.study.split("-")[0]
        out = Path(args.out) if args.out else Path("results") / name
        run_paper_study(args.study, options=options, out_dir=out,
                        sessions_dir=args.data_dir, seed=args.seed, seeds=_seeds(args.seeds))
        print(f"report: {write_report(out, name=name)}")
        return 0
    study = _resolve_study(args.study, args.data_dir)
    out = Path(args.out) if args.out is not None else Path("results") / study.name
    result = run_study(study, out_dir=out, jobs=options.jobs, executor=options.executor,
                       scheduler=options.scheduler, cache_dir=options.cache_dir, progress=options.progress)
    print(result.summary())
    print(f"report: {write_report(out, study=study, recordings=result.sessions)}")
    return 0


def _sizes(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        sizes = tuple(int(s) for s in text.split(","))
    except ValueError:
        raise StudyError(f"--sizes {text!r}: expected integers separated by commas, e.g. 6,10,14") from None
    if not sizes or min(sizes) < 2:
        raise StudyError(f"--sizes {text!r}: give cohort sizes of at least 2 subjects")
    return sizes


def run_power(args) -> int:
    import importlib

    from pipeline.engine import EngineOptions
    from pipeline.report import write_report

    options = EngineOptions(jobs=args.jobs, executor=args.executor, scheduler=args.scheduler,
                            cache_dir=args.cache_dir, progress=not args.no_progress)
    module, function = POWER_STUDIES[args.study].split(":")
    runner = getattr(importlib.import_module(module), function)
    out = Path(args.out) if args.out else Path("results") / args.study
    settings = {"seed": args.seed, "population": args.population, "sizes": _sizes(args.sizes),
                "n_cohorts": args.cohorts, "cohort_seed": args.cohort_seed}
    result = runner(out, options=options, **{k: v for k, v in settings.items() if v is not None})
    print(f"wrote {', '.join(result['outputs'])}")
    print(f"report: {write_report(out, name=args.study)}")
    return 0


def _show_warning(message, category, filename, lineno, file=None, line=None):
    log.warning("%s", message)


def main(argv: list[str] | None = None) -> int:
    pause_collection()  # until the work starts (rehab_core.startup): the imports' objects are not scanned
    try:
        return _main(argv)
    finally:
        resume_collection()


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = configure_logging(log_level(getattr(args, "verbose", 0) or 0, getattr(args, "quiet", 0) or 0))
    previous = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        if args.command == "info":
            return run_info(args)
        if args.command == "import":
            return run_import(args)
        if args.command == "convert":
            return run_convert(args)
        if args.command == "run":
            return run_run(args)
        if args.command == "power":
            return run_power(args)
        from stats import cli as stats_cli

        return stats_cli.run(args)
    except RehabError as err:
        print(f"error: {_one_line(err)}", file=sys.stderr)
        log.debug("%s: %s", type(err).__name__, err, exc_info=True)
        return 2
    except OSError as err:  # a path that is not what it should be: missing, a file for a folder, no permission
        where = err.filename if err.filename is not None else _subject(args)
        what = "no such file or folder" if isinstance(err, FileNotFoundError) else (err.strerror or str(err))
        print(f"error: {where}: {_one_line(what)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # noqa: BLE001 - the last safety net: one line, never a traceback
        print(f"error: {_subject(args)}: {type(err).__name__}: {_one_line(err)[:300]} (an internal error of rehab "
              f"{__version__}; please report it)", file=sys.stderr)
        return 2
    finally:
        warnings.showwarning = previous
        _remove_logging(handler)


def _one_line(err) -> str:
    return " ".join(str(err).split()) or type(err).__name__


def _subject(args) -> str:
    """What the command was working on, for an error line."""
    for name in ("path", "file", "study"):
        if getattr(args, name, None):
            return str(getattr(args, name))
    return "rehab"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

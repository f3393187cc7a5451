"""The ``gg-taichi`` command line.

Examples::

    gg-taichi check experiments/fig2-constant-eps.yaml
    gg-taichi run experiments/fig2-constant-eps.yaml            # -> data/fig2-constant-eps.nc
    gg-taichi run SPEC -o out.nc --arch cpu --force
    gg-taichi run A.yaml B.yaml --out-dir data/mine                # one process: kernels compiled once per scene
    gg-taichi run SPEC --scheduler tcp://127.0.0.1:8786          # replicas on a Dask cluster
    gg-taichi bench --cases elastic-1e3 --repeats 7

Exit codes: 0 ok; 2 bad input (one line on stderr naming the key or file and
what to do); 3 the run stopped for a physical reason (dataset kept, marked
incomplete); 4 under report --strict, a failed check or an incomplete run (inconclusive
checks pass); 130 interrupted.

``run`` checks the dataset path before anything is written: it must not be a
folder, lie under a file, or name an existing file that is not a gg-taichi
dataset (a run never overwrites other files), and its folder must be writable.
"""

import argparse
import atexit
import contextlib
import os
import signal
import sys
import threading

EXIT_OK, EXIT_INPUT, EXIT_PHYSICS, EXIT_STRICT, EXIT_INTERRUPTED = 0, 2, 3, 4, 130
EXIT_BUG = 1  # an internal error: Python's own exit code for an uncaught exception


def _fail(msg: str, code: int = EXIT_INPUT) -> int:
    print(f"gg-taichi: {msg}", file=sys.stderr)
    return code


def _parser():
    p = argparse.ArgumentParser(prog="gg-taichi", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    from . import __version__

    p.add_argument("--version", action="version", version=f"gg-taichi {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    r = sub.add_parser("run", help="run specs into netCDF datasets",
                       description="Run each SPEC (YAML) into a dataset, in one process: specs and sweep points of "
                                   "one scene share its compiled kernels. Example: gg-taichi run "
                                   "experiments/fig2-constant-eps.yaml -o data/fig2.nc. With several specs each goes "
                                   "on after another's physical stop; the exit code is the worst (2 > 3 > 0).")
    r.add_argument("spec", nargs="+", metavar="SPEC", help="experiment spec(s) (YAML)")
    r.add_argument("-o", "--out", help="dataset path, one spec only (default <out-dir>/<name>.nc; a folder stem "
                                       "for sweeps)")
    r.add_argument("--out-dir", default="data", help="folder of the datasets named after their specs (default data)")
    r.add_argument("--arch", help="override backend.arch: auto, cpu, cuda, vulkan or metal")
    r.add_argument("--force", action="store_true", help="rerun even if an up-to-date dataset exists")
    r.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, e.g. tcp://127.0.0.1:8786")
    r.add_argument("--no-progress", action="store_true", help="no progress output")
    c = sub.add_parser("check", help="validate a spec only",
                       description="Validate SPEC and print its runs. Example: gg-taichi check spec.yaml")
    c.add_argument("spec")
    rp = sub.add_parser("report", help="HTML validation report of datasets",
                        description="Figures and checks of DATASET(s). Example: gg-taichi report "
                                    "data/fig2-constant-eps.nc -o reports/fig2-constant-eps.html --json "
                                    "reports/fig2-constant-eps.json --strict")
    rp.add_argument("datasets", nargs="+", metavar="DATASET")
    rp.add_argument("-o", "--out", required=True, help="HTML file (reports/index.html is updated beside it)")
    rp.add_argument("--json", help="also write the checks as JSON")
    rp.add_argument("--strict", action="store_true",
                    help="exit 4 if the verdict is fail or incomplete (inconclusive passes)")
    rp.add_argument("--bench", metavar="BENCH_JSON",
                    help="add the performance page from a `make bench` JSON (bench-results/bench.json); "
                         "a .json among the DATASETs does the same")
    st = sub.add_parser("study", help="a speed-against-error study into a netCDF dataset",
                        description="Run the study that SPEC's top-level key `study:` names "
                                    "(sbm-speed-error, edmd-ensemble-error, edmd-precision, tamsd-grid; "
                                    "a plain SBM spec is the sbm-speed-error study; see "
                                    "experiments/studies/README.md). Example: gg-taichi study "
                                    "experiments/studies/edmd-ensemble-error.yaml -o data/edmd-ensemble-error.nc")
    st.add_argument("spec", help="study spec (YAML)")
    st.add_argument("-o", "--out", required=True, help="study dataset (netCDF)")
    st.add_argument("--dt", type=float, nargs="+",
                    help="sbm-speed-error only: step caps (default: the spec's dt list, else sbm.dt x 1, 2, ..., 64; "
                         "the exact integrator also runs uncapped, dt = inf)")
    sub.add_parser("bench", help="measure the engine (see `gg-taichi bench --help`)", add_help=False)
    return p


def _report(args, leave: bool = False) -> int:
    """``gg-taichi report``; ``leave``: the process is the command itself: it imports matplotlib lean
    (``report.plotting.lean_matplotlib``) and ends by :func:`_leave`."""
    # one BLAS thread (unless the user chose): the checks' many small fits gain nothing from a second, and its
    # spinning between calls takes the core the forked figure workers draw on (a report ~1.5 s slower on 2
    # cores). Read when NumPy loads, which the report's import does first.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from . import report
    from .files import OutputError
    from .report.plotting import lean_matplotlib

    if leave:  # the process is this command, which only draws: no property lists in matplotlib's set() docs
        lean_matplotlib()

    try:
        out, verdict = report.write_report(args.datasets, args.out, args.json, bench=args.bench)
    except (report.ReportError, OutputError) as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"{exc.filename or args.out}: {exc.strerror or exc}; check the path")
    print(f"wrote: {out} (verdict: {verdict})", file=sys.stderr)
    # inconclusive checks are not failures; a run that stopped short of its spec is
    code = EXIT_STRICT if (args.strict and verdict in ("fail", "incomplete")) else EXIT_OK
    if leave and _may_leave():
        _leave(code)
    return code


def _may_leave(taichi: bool = False) -> bool:
    """Whether the process may end without its teardown: no Taichi runtime (whose exit writes the offline
    cache) unless ``taichi`` (:func:`_leave` stops it first), no Dask client, no profiler, tracer or
    coverage, which write their results at exit, and no child process of multiprocessing's still running
    (:func:`_children_alive`)."""
    return ((taichi or "taichi" not in sys.modules) and "coverage" not in sys.modules
            and "distributed" not in sys.modules and sys.getprofile() is None and sys.gettrace() is None
            and not _children_alive())


def _children_alive() -> bool:
    """Whether a child that multiprocessing started still runs (those that ended are reaped here). ``os._exit``
    would orphan it, and an orphan that still holds this process's stdout or stderr keeps whoever reads them
    waiting: the normal exit joins it instead."""
    mp = sys.modules.get("multiprocessing")
    return mp is not None and bool(mp.active_children())


def _leave(code: int, taichi: bool = False) -> None:
    """End the process now, without the interpreter's teardown: freeing matplotlib's and NumPy's modules
    and objects took ~0.3 s of a 4 s report, and Taichi's modules and runtime ~0.2 s of a 3.6 s tiny run; and
    Taichi 1.7.4's teardown crashes now and then on a busy machine (SIGSEGV once the last line has run).
    Only for a command whose outputs are all written, renamed and closed (the report's are, by
    ``atomic_write``; a run's datasets are renamed into place), run as the process itself (:func:`main` with
    argv None), and where :func:`_may_leave`. ``taichi``: Taichi is stopped first (its program's finalize
    writes the kernels compiled into the offline cache), then the exit handlers run (Taichi's temporary files)."""
    if taichi:
        backend = sys.modules.get("gg_taichi.backend")
        if backend is not None:
            backend.shutdown()
        atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe or stream: nothing more can reach it
            pass
    os._exit(code)


def _interrupt(signum, frame):
    raise KeyboardInterrupt


@contextlib.contextmanager
def _sigterm_interrupts():
    """SIGTERM raises KeyboardInterrupt while a command works, so that a terminated run or study cleans up as
    on Ctrl-C; the previous handler is back afterwards, so that Python code calling :func:`main` keeps its
    own (one that C code set, which Python cannot name, becomes the default). Only the main thread may set a
    handler: called from another thread, SIGTERM keeps the process's."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


def main(argv=None, restart: bool | None = None) -> int:
    """The command line; argv None: ``sys.argv``, and the process is the command itself.  restart: ``run``
    may restart Taichi between specs, which frees every Taichi object of the process
    (``harness.tasks.prepare_backend``): the default allows it only to the command itself (argv None), not to
    Python code that calls main() with its own objects alive. ``report`` and ``run`` as the command itself end
    the process once their files are written (``_leave``): Python code calls main() with an argv."""
    parser = _parser()
    args, rest = parser.parse_known_args(argv)
    if args.command == "bench":
        from .bench import cpu as bench

        return bench.main(rest)
    if rest:
        return _fail(f"unrecognised arguments: {' '.join(rest)}; see gg-taichi --help")
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    if args.command == "report":
        return _report(args, leave=argv is None)
    if args.command == "study":
        code = _study(args)
        if argv is None and _may_leave(taichi=True):  # its dataset is written: no teardown (Taichi's may crash)
            _leave(code, taichi=True)
        return code
    from . import specs

    try:
        if args.command == "run":
            code = _run([specs.load_spec(path) for path in args.spec], args,
                        sys.argv[1:] if argv is None else list(argv), argv is None if restart is None else restart)
            if argv is None and _may_leave(taichi=True):
                _leave(code, taichi=True)
            return code
        spec = specs.load_spec(args.spec)
    except specs.SpecError as exc:
        return _fail(str(exc))
    if args.command == "check":
        from .harness.estimate import estimate

        for run in specs.expand_sweep(spec):
            print(f"ok: {run.name} ({run.model}, {run.replicas} replicas, hash {specs.spec_hash(run)[:12]})")
            for line in estimate(run).lines():
                print(f"  {line}")
        return EXIT_OK
    return _fail(f"unknown command {args.command!r}; see gg-taichi --help")  # pragma: no cover


def _study(args) -> int:
    """``gg-taichi study SPEC -o OUT.nc``: the study named by SPEC (gg_taichi.studies)."""
    from . import studies

    log = lambda m: print(m, file=sys.stderr)  # noqa: E731

    def work():
        study, scene, fn = studies.load_study(args.spec)
        if args.dt is not None and study.study != "sbm-speed-error":
            return _fail(f"--dt: only for the sbm-speed-error study ({args.spec} is {study.study}); drop --dt")
        studies.check_output(args.out, [args.spec])
        opts = {"dt": args.dt} if args.dt is not None else {}
        with _sigterm_interrupts():
            fn(study, scene, args.out, log=log, source=args.spec, **opts)
        print(f"wrote: {args.out}", file=sys.stderr)
        return EXIT_OK

    return _command(work, interrupted=f"interrupted; no study dataset was written. Rerun: gg-taichi study "
                                      f"{args.spec} -o {args.out}",
                    os_error=lambda exc: f"{exc.filename or args.out}: {exc.strerror or exc}; check the path")


def _command(work, *, interrupted: str, os_error) -> int:
    """Run a command's ``work()`` (its exit code, or None for 0) and turn the failures every command shares into
    one line and an exit code: bad input (a spec, a backend, a placement, an unsupported feature: 2), a physical
    stop (3), Taichi failing on a backend (2), an interrupt (130), and a file error (2, ``os_error(exc)``'s
    line). Anything else is a bug, and keeps its traceback."""
    from . import backend, harness, specs
    from .engine.placement import PlacementError

    try:
        code = work()
    except (specs.SpecError, backend.BackendError, PlacementError, NotImplementedError) as exc:
        return _fail(str(exc))
    except harness.RunStopped as exc:
        return _fail(str(exc), EXIT_PHYSICS)
    except RuntimeError as exc:
        msg = _taichi_failure(exc)
        if msg is None:
            raise
        return _fail(msg)
    except KeyboardInterrupt:
        return _fail(interrupted, EXIT_INTERRUPTED)
    except OSError as exc:
        return _fail(os_error(exc))
    return EXIT_OK if code is None else code


def _taichi_failure(exc: BaseException) -> str | None:
    """One line for an error raised inside Taichi (a kernel that a backend cannot compile or
    run: SPIR-V codegen, a driver); None for anything else, which stays a bug to see."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    if not frames or ("/taichi/" not in frames[-1].filename.replace("\\", "/")
                      and not type(exc).__module__.startswith("taichi")):
        return None
    from . import backend

    cur = backend.current()
    where = cur.arch if cur is not None else "the backend"
    text = str(exc).strip().splitlines()
    return (f"backend.arch: Taichi failed on {where} ({(text[0] if text else type(exc).__name__)[:300]}); "
            "use --arch cpu")


def _rerun_command(argv) -> str:
    """The command line that was run, quoted for a shell."""
    import shlex

    return "gg-taichi " + shlex.join(argv)


def _run(spec_list, args, argv, restart: bool) -> int:
    """``gg-taichi run SPEC [SPEC ...]``: every spec's outputs are checked before any runs; then each runs in
    this process (Taichi starts afresh only for another backend or an engine not compiled yet:
    ``harness.tasks.prepare_backend``), and a physical stop (exit 3) or a bad input found while running (2)
    of one spec does not stop the next, nor does a bug (its traceback printed, exit 1) where other specs are
    given; an interrupt stops all."""
    from pathlib import Path

    from . import backend, harness, specs

    if args.arch is not None and args.arch not in backend.ARCHES:
        return _fail(f"--arch: unknown arch {args.arch!r}; use one of {', '.join(backend.ARCHES)}")
    for spec in spec_list:
        if args.arch == "metal" and spec.backend.precision == "f64":
            return _fail(f"--arch metal: Taichi has no f64 on metal and {spec.name} asks for backend.precision: "
                         "f64; set precision: f32 in the spec or use --arch cpu")
    if args.out and len(spec_list) > 1:
        return _fail(f"-o names one dataset and {len(spec_list)} specs were given; use --out-dir DIR "
                     "(each spec writes DIR/<name>.nc)")
    seen = {}
    for path, spec in zip(args.spec, spec_list):
        target = Path(args.out) if args.out else harness.default_output(spec, args.out_dir)
        if target in seen:
            return _fail(f"{path} and {seen[target]} both write {target} (the same name: {spec.name}); "
                         "rename one, or run them apart with -o")
        seen[target] = path
        try:  # every output checked before anything runs: a late refusal must not follow finished work
            harness.check_writable(target)
        except specs.SpecError as exc:
            return _fail(str(exc))

    def os_error(exc):
        if args.scheduler:
            return (f"cannot reach the Dask scheduler {args.scheduler} ({exc}); start one with `dask scheduler` "
                    "or drop --scheduler")
        return f"{exc.filename or ''}: {exc.strerror or exc}; check the path"

    rerun = _rerun_command(argv)
    codes = []
    for spec in spec_list:
        def work(spec=spec):
            with _sigterm_interrupts():
                harness.run_spec(spec, args.out, out_dir=args.out_dir, arch=args.arch, force=args.force,
                                 scheduler=args.scheduler, progress=not args.no_progress,
                                 log=lambda m: print(m, file=sys.stderr), restart=restart)

        try:
            code = _command(work, os_error=os_error,
                            interrupted=f"interrupted; no dataset was left half-written (finished ones are kept). "
                                        f"Rerun: {rerun}")
        except Exception:  # a bug, not bad input (_command makes those one line): alone, it ends the call as any
            if len(spec_list) == 1:  # uncaught error does; with other specs, they go on (one bug once took out
                raise  # every hard case after it)
            import traceback

            traceback.print_exc()
            print(f"gg-taichi: {spec.name}: internal error, a bug (its traceback is above); the other specs go on",
                  file=sys.stderr)
            code = EXIT_BUG
        if code == EXIT_INTERRUPTED:
            return code
        codes.append(code)
    if len(spec_list) > 1 and any(codes):
        print("gg-taichi: " + ", ".join(f"{s.name}: exit {c}" for s, c in zip(spec_list, codes)), file=sys.stderr)
    return next((c for c in (EXIT_BUG, EXIT_INPUT, EXIT_PHYSICS) if c in codes), max(codes))


if __name__ == "__main__":
    sys.exit(main())

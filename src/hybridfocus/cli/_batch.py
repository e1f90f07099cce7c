"""``hybridfocus batch``: many inputs, one ``run`` each, spread over Dask workers (L3).

Every input (video, image folder, bag) is one task; each writes ``DIR/<name>/`` exactly as
``hybridfocus run`` would (with the same options, the same files: file inputs replay
deterministically). ``DIR/index.json`` and ``DIR/index.csv`` list every input with its status,
frames, frames with a focus, novel targets and wall time; they are rewritten (atomically) as
tasks finish, so an interrupted batch leaves a correct index of what is done.

A ``LocalCluster`` on 127.0.0.1 with ``--workers`` processes of one thread each (numba and BLAS
pinned to one thread: N workers use N cores) is started unless ``--scheduler`` names an
existing Dask scheduler. Inputs whose outputs are complete are skipped (``--force`` redoes
them); an input that fails is reported in the index and does not stop the others; a worker that
dies is replaced and its task retried by Dask.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import logging
import os
import time
from pathlib import Path
from typing import Any

from . import CLIError

__all__ = ["register", "run_input", "plan_outputs", "INDEX_COLUMNS"]

log = logging.getLogger("hybridfocus.batch")

#: columns of index.csv (index.json holds the same records)
INDEX_COLUMNS = ("input", "output", "status", "frames", "frames_with_focus", "novel_targets", "wall_s", "skipped", "error")

#: one thread per worker process: N workers use N cores
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def register(subparsers: argparse._SubParsersAction) -> None:
    from ._run import add_pipeline_arguments

    p = subparsers.add_parser(
        "batch",
        help="run the curiosity loop on many inputs, in parallel on Dask workers",
        description="Run `hybridfocus run` on every input (video, image folder, ROS bag, MCAP), one Dask task each: "
                    "a local cluster on this machine (--workers) or an existing scheduler (--scheduler). "
                    "Outputs: DIR/<input name>/ as `run` writes them (with its report.html), plus DIR/index.json, DIR/index.csv "
                    "and DIR/index.html (a page linking every input's report).",
    )
    p.add_argument("inputs", nargs="+", help="videos, image folders, ROS 1/2 bags or MCAP files")
    p.add_argument("--out", required=True, help="output folder")
    w = p.add_argument_group("workers")
    w.add_argument("--workers", type=int, default=None, help="local worker processes, one core each (default: the cores of this machine)")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS", help="use an existing Dask scheduler, e.g. tcp://10.0.0.5:8786, instead of a local cluster")
    w.add_argument("--force", action="store_true", help="redo inputs whose outputs are already complete")
    w.add_argument("--progress", dest="progress", action="store_true", default=None, help="progress bar over the inputs (default: on a terminal)")
    w.add_argument("--quiet", dest="progress", action="store_false", help="no progress bar")
    add_pipeline_arguments(p)
    p.add_argument("--fps", type=float, default=None, help="frame rate for inputs without timestamps (image folders)")
    p.add_argument("--topic", default=None, help="image topic of bags / MCAP files (default: their only image topic)")
    p.add_argument("--no-report", action="store_true", help="no report.html per input")
    p.set_defaults(func=_main)


def plan_outputs(inputs: list[str], out: Path) -> list[tuple[str, Path]]:
    """One output folder per input, named after it (``-2``, ``-3``, ... where names repeat), in input order."""
    used: set[str] = set()
    plan = []
    for spec in inputs:
        p = Path(spec)
        stem = p.stem if p.suffix else p.name
        if stem in ("", ".", ".."):  # ".." named the output folder's parent
            stem = "input"
        name, n = stem, 1
        while name in used:  # "a-2" may be an input's own name: never two inputs in one folder
            n += 1
            name = f"{stem}-{n}"
        used.add(name)
        plan.append((spec, out / name))
    return plan


def _run_options(args: argparse.Namespace, argv: list[str]) -> list[str]:
    """The options of the batch command line that `run` takes (everything but the inputs and batch's own)."""
    own_flags = {"--workers": 1, "--scheduler": 1, "--out": 1, "--force": 0, "--progress": 0, "--quiet": 0}
    out, i = [], 0
    inputs = set(args.inputs)
    while i < len(argv):
        a = argv[i]
        key = a.split("=", 1)[0]
        if key in own_flags:
            i += 1 + (own_flags[key] if "=" not in a else 0)
            continue
        if a in inputs:
            i += 1
            continue
        out.append(a)
        i += 1
    return out


def run_input(spec: str, out_dir: str, run_argv: list[str]) -> dict[str, Any]:
    """Run one input as `hybridfocus run SPEC --out OUT_DIR RUN_ARGV...` would, on a worker.

    Returns the index record; an error becomes ``status = "error: ..."`` (the task succeeds), so one
    bad input never stops the batch.
    """
    from pathlib import Path

    from ..io import open_source
    from ._run import FOCUS_BUILDERS, _params, execute_run

    for k, v in WORKER_ENV.items():
        os.environ.setdefault(k, v)
    t0 = time.perf_counter()
    rec: dict[str, Any] = {"input": spec, "output": out_dir, "status": "error", "frames": 0, "frames_with_focus": 0,
                           "novel_targets": None, "wall_s": None, "skipped": False, "error": ""}
    try:
        args = _run_args(spec, out_dir, run_argv)
        source = open_source(args.input, fps=args.fps, max_frames=args.max_frames, topic=args.topic)
        if getattr(source, "is_live", False):
            raise CLIError(f"{spec} is a live source (a camera); batch takes recorded inputs")
        with source:
            pipeline = FOCUS_BUILDERS[args.focus](args)
            try:
                summary = execute_run(source, Path(out_dir), pipeline, video=not args.no_video, params=_params(args),
                                      progress=False)
            finally:
                close = getattr(pipeline, "close", None)
                if callable(close):
                    close()
        if not args.no_report:
            from ._run import _write_report

            _write_report(Path(out_dir))
        goals = getattr(getattr(pipeline, "hybrid", None), "goals_", None)
        rec.update(status=summary["status"], frames=summary["frames"], frames_with_focus=summary["frames_with_focus"],
                   novel_targets=None if goals is None else len(goals))
    except SystemExit as exc:  # argparse
        rec["error"] = f"bad options ({exc})"
    except Exception as exc:  # reported in the index; the batch goes on
        rec["status"] = "error"
        rec["error"] = f"{type(exc).__name__}: {exc}"
    rec["wall_s"] = time.perf_counter() - t0
    return rec


def _run_args(spec: str, out_dir: str | Path, run_argv: list[str]) -> argparse.Namespace:
    """The checked options of ``hybridfocus run SPEC --out OUT_DIR RUN_ARGV...``."""
    from . import build_parser
    from ._run import _check_args

    args = build_parser().parse_args(["run", spec, "--out", str(out_dir), *run_argv])
    _check_args(args)
    return args


def _expected_params(spec: str, out_dir: Path, run_argv: list[str]) -> Any:
    """The ``parameters`` a run of ``spec`` into ``out_dir`` records in its summary (as JSON reads them back)."""
    from ._run import _params

    try:
        args = _run_args(spec, out_dir, run_argv)
    except (SystemExit, CLIError):
        return None
    return json.loads(json.dumps(_params(args), default=str))


def _complete(spec: str, out_dir: Path, run_argv: list[str]) -> dict[str, Any] | None:
    """The index record of an input whose outputs are complete (summary says so) and were written
    for this input with these options, else None."""
    try:
        summary = json.loads((out_dir / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if summary.get("status") != "complete" or not (out_dir / "focus.csv").exists() or not (out_dir / "perplexity.npz").exists():
        return None
    if summary.get("parameters") != _expected_params(spec, out_dir, run_argv):
        log.info("%s: %s holds the run of another input or other options; running it again", spec, out_dir)
        return None
    return {"input": spec, "output": str(out_dir), "status": "complete", "frames": summary.get("frames", 0),
            "frames_with_focus": summary.get("frames_with_focus", 0), "novel_targets": summary.get("novel_targets"),
            "wall_s": summary.get("wall_s"), "skipped": True, "error": ""}


def _collect_finished(records: list[dict[str, Any]], plan: list[tuple[str, Path]], todo: list[int], run_argv: list[str],
                      since_ns: int) -> None:
    """Mark the inputs of ``todo`` still pending in ``records`` complete where this batch
    (started at ``since_ns``, wall clock) wrote their complete outputs."""
    for i in todo:
        if records[i]["status"] is None:
            try:
                fresh = (plan[i][1] / "summary.json").stat().st_mtime_ns >= since_ns
            except OSError:
                continue
            done = _complete(plan[i][0], plan[i][1], run_argv) if fresh else None
            if done is not None:
                records[i] = {**done, "skipped": False}


def write_index(out: Path, records: list[dict[str, Any]]) -> None:
    """index.json and index.csv, atomically."""
    from ..io import write_json_atomic
    from ..io.writers import atomic_path

    done = [r for r in records if r.get("status") is not None]
    write_json_atomic(out / "index.json", {
        "inputs": len(records),
        "complete": sum(r["status"] == "complete" for r in done),
        "failed": sum(r["status"] != "complete" for r in done),
        "records": records,
    })
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(INDEX_COLUMNS)
    for r in records:
        w.writerow(["" if r.get(k) is None else (f"{r[k]:.3f}" if isinstance(r.get(k), float) else r.get(k)) for k in INDEX_COLUMNS])
    with atomic_path(out / "index.csv") as tmp:
        tmp.write_text(buf.getvalue())
    with atomic_path(out / "index.html") as tmp:
        tmp.write_text(_index_html(out, records), encoding="utf-8")


def _index_html(out: Path, records: list[dict[str, Any]]) -> str:
    """The batch's page: one row per input, linking to its report.html (self-contained, no script)."""
    import html

    rows = []
    for r in records:
        d = Path(r["output"])
        rel = f"{d.name}/report.html"
        link = f"<a href='{html.escape(rel)}'>report</a>" if (out / rel).exists() else ""
        cells = [r["input"], r.get("status") or "pending", r.get("frames"), r.get("frames_with_focus"), r.get("novel_targets"),
                 "" if r.get("wall_s") is None else f"{r['wall_s']:.1f} s", "skipped" if r.get("skipped") else "", r.get("error") or ""]
        rows.append("<tr>" + "".join(f"<td>{html.escape('' if c is None else str(c))}</td>" for c in cells) + f"<td>{link}</td></tr>")
    head = "".join(f"<th>{h}</th>" for h in ("input", "status", "frames", "frames with a focus", "novel targets", "wall",
                                             "", "error", ""))
    return ("<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>hybridfocus batch</title><style>"
            "body{font-family:system-ui,sans-serif;margin:24px} table{border-collapse:collapse;font-size:0.9em}"
            "td,th{border:1px solid #ddd;padding:3px 8px;text-align:left}</style></head><body>"
            f"<h1>hybridfocus batch: {len(records)} inputs</h1><table><tr>{head}</tr>{''.join(rows)}</table></body></html>")


def _warm() -> float:
    """Load (or compile once into numba's cache) the loop's kernels on a worker before its first task."""
    import numpy as np

    from ..pipeline import build_bottom_up_pipeline

    for k, v in WORKER_ENV.items():
        os.environ.setdefault(k, v)
    t0 = time.perf_counter()
    pipe = build_bottom_up_pipeline(refine_samples=2000)
    rng = np.random.default_rng(0)
    for i in range(3):
        pipe.step(rng.integers(0, 256, (120, 160, 3), dtype=np.uint8), i * 100_000_000)
    return time.perf_counter() - t0


def _main(args: argparse.Namespace) -> int:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise CLIError("batch needs Dask: pip install 'hybridfocus[batch]'") from exc
    from tqdm import tqdm

    argv = list(getattr(args, "_argv", []))
    argv = argv[argv.index("batch") + 1:] if "batch" in argv else argv
    run_argv = _run_options(args, argv)
    out = Path(args.out)
    missing = [s for s in args.inputs if not Path(s).exists()]
    if missing:
        raise CLIError(f"input(s) not found: {', '.join(missing)}")
    if args.workers is not None and args.workers < 1:
        raise CLIError(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise CLIError("give --workers (a local cluster) or --scheduler (an existing one), not both")
    # the options are checked once here, as `run` would, before any worker starts
    try:
        _run_args(args.inputs[0], out, run_argv)
    except SystemExit as exc:
        raise CLIError(f"bad run options: {' '.join(run_argv)}") from exc
    out.mkdir(parents=True, exist_ok=True)
    plan = plan_outputs(list(args.inputs), out)
    records: list[dict[str, Any]] = [{"input": s, "output": str(d), "status": None, "frames": None, "frames_with_focus": None,
                                      "novel_targets": None, "wall_s": None, "skipped": False, "error": ""} for s, d in plan]
    todo = []
    for i, (spec, d) in enumerate(plan):
        done = None if args.force else _complete(spec, d, run_argv)
        if done is not None:
            records[i] = done
        else:
            todo.append(i)
    write_index(out, records)
    log.info("%d inputs: %d to run, %d complete already (--force redoes them)", len(plan), len(todo), len(plan) - len(todo))
    if not todo:
        return 0
    cluster = None
    n_workers = args.workers or os.cpu_count() or 1
    if args.scheduler:
        client = Client(args.scheduler)
    else:
        cluster = LocalCluster(n_workers=min(n_workers, len(todo)), threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None, env=dict(WORKER_ENV), silence_logs=logging.WARNING)
        logging.getLogger("distributed").setLevel(logging.WARNING)
        client = Client(cluster)
    bar = tqdm(total=len(todo), unit="input", disable=(None if args.progress is None else not args.progress))
    t0 = time.perf_counter()
    interrupted = False
    started_ns = time.time_ns()
    try:
        client.run(_warm)
        futures = {client.submit(run_input, plan[i][0], str(plan[i][1]), run_argv, key=f"hybridfocus-run-{i}-{plan[i][1].name}",
                                 pure=False): i for i in todo}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                records[i] = fut.result()
            except Exception as exc:  # the task itself failed (e.g. its worker died too often)
                records[i].update(status="error", error=f"{type(exc).__name__}: {exc}")
            write_index(out, records)
            r = records[i]
            if r["status"] == "complete":
                log.info("%s: complete, %s frames", r["input"], r["frames"])
            else:
                log.error("%s: %s", r["input"], r["error"] or r["status"])
            bar.update(1)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
        if interrupted:
            # inputs that finished while the batch was stopping wrote complete outputs whose
            # results were never collected: the index reads them from their summaries
            _collect_finished(records, plan, todo, run_argv, started_ns)
            write_index(out, records)
            log.error("interrupted: the index lists what is complete; run the same command again to go on")
    failed = [r for r in records if r["status"] != "complete"]
    log.info("batch done in %.1f s: %d complete, %d failed; index %s", time.perf_counter() - t0,
             sum(r["status"] == "complete" for r in records), len(failed), out / "index.json")
    return 1 if failed else 0


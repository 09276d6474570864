"""Command line: ``skillweave demo | list | reproduce NAME | inspect WHAT | data import|export|inspect | serve``."""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

from rich.console import Console

from skillweave.core.validation import InvalidInputError
from skillweave.experiments.registry import EXPERIMENTS, get_experiment
from skillweave.sweep import SweepBackend

# `inspect` subcommands: name -> (module, help). Each module has add_arguments(parser) and main(args).
INSPECTORS: dict[str, tuple[str, str]] = {
    "trace": ("skillweave.compose.inspect_trace", "plot a saved composer trace (Fig 16 style)"),
    "gse": ("skillweave.scoring.inspect", "Goal Score Estimator diagnostics on held-out demonstrations"),
    "dynamics": ("skillweave.dynamics.inspect", "n-step latent dynamics error and decoded futures"),
    "selection": ("skillweave.compose.inspect_selection", "decision agreement and outcome calibration of a run"),
}


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (``--seeds 0`` or ``-3`` would run nothing or crash late)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer (>= 1), got {value}")
    return value


def check_out_dir(out: Path) -> str | None:
    """Why ``out`` cannot hold a run's outputs (``None`` if it can): checked before any work starts.

    Creates the folder if missing and writes then removes a probe file, so a read-only folder is found
    now and not after the run has computed.
    """
    if out.exists() and not out.is_dir():
        return f"--out {out} is an existing file, not a folder"
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".skillweave-write-probe"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        return f"--out {out} is not writable: {e.strerror or e}"
    return None


def _backend(args: argparse.Namespace) -> SweepBackend:
    return SweepBackend(kind=args.backend, workers=args.workers, address=args.ray_address)


def _add_backend_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=["local", "ray"], default="local", help="where sweep cells run")
    p.add_argument("--workers", type=positive_int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: RAY_ADDRESS or local)")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("skillweave")
    except PackageNotFoundError:  # running from a source tree that was never installed
        from skillweave import __version__

        return __version__


def build_parser(with_inspectors: bool = True) -> argparse.ArgumentParser:
    """The argument parser; ``with_inspectors=False`` skips importing the ``inspect`` modules (torch)."""
    parser = argparse.ArgumentParser(prog="skillweave", description=__doc__)
    parser.add_argument("--version", action="version", version=f"skillweave {_version()}")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="the default main job: a short composition run, table + plots")
    demo.add_argument("--out", type=Path, default=Path("outputs/demo"))
    _add_backend_args(demo)

    sub.add_parser("list", help="list the reproducible experiments")

    rep = sub.add_parser("reproduce", help="reproduce a thesis table/figure: writes NAME.json + PNGs")
    rep.add_argument("name", choices=sorted(EXPERIMENTS))
    rep.add_argument("--quick", action="store_true", help="fewer seeds/trials, the same models and code")
    rep.add_argument("--seeds", type=positive_int, default=None, help="override the number of evaluation seeds")
    rep.add_argument("--out", type=Path, default=None, help="output folder (default: outputs/NAME)")
    _add_backend_args(rep)

    srv = sub.add_parser("serve", help="local web app: teleoperate with LfII, node Q&A, label paths, watch traces")
    srv.add_argument("--task", default="navigation2d", help="teleoperation task the page opens with")
    srv.add_argument("--port", type=int, default=8765)
    srv.add_argument("--host", default="127.0.0.1", help="bind address (default: localhost only)")
    srv.add_argument("--data", type=Path, default=Path("outputs/app"), help="recordings, answers and labels")
    srv.add_argument("--traces", type=Path, default=Path("outputs"), help="folder searched for *trace*.json")

    ins = sub.add_parser("inspect", help="diagnostics for saved traces and models")
    ins_sub = ins.add_subparsers(dest="what", required=True)
    for name, (module, help_) in INSPECTORS.items():
        p = ins_sub.add_parser(name, help=help_)
        p.set_defaults(_inspector=module)
        if not with_inspectors:
            continue
        try:
            importlib.import_module(module).add_arguments(p)
        except ModuleNotFoundError:
            p.set_defaults(_missing=True)

    from skillweave.data import convert

    data = sub.add_parser("data", help="datasets in and out: LeRobot v3 and robomimic import / export / inspect")
    convert.add_arguments(data)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    # The inspectors import torch; only `inspect` needs their arguments, so `list` stays fast.
    parser = build_parser(with_inspectors=bool(argv) and argv[0] == "inspect")
    args = parser.parse_args(argv)
    console = Console()
    if args.command in ("demo", "reproduce"):
        args.out = args.out or Path("outputs") / args.name
        problem = check_out_dir(args.out)
        if problem:
            parser.error(problem)  # exits 2 with the usage line, before any model is trained
    if args.command == "list":
        for e in EXPERIMENTS.values():
            console.print(f"[bold]{e.name:22s}[/bold] {e.summary}")
        return 0
    if args.command == "demo":
        from skillweave import demo

        return demo.main(args.out, _backend(args), console)
    if args.command == "reproduce":
        module = get_experiment(args.name)
        config = module.make_config(quick=args.quick, seeds=args.seeds)
        out = args.out
        t0 = time.perf_counter()
        module.run(config, out, _backend(args))
        console.print(f"[green]{args.name}[/green] done in {time.perf_counter() - t0:.1f}s -> {out}")
        return 0
    if args.command == "serve":
        try:
            from skillweave.app.serve import main as serve_main
        except ModuleNotFoundError as e:  # the web stack is an optional extra
            console.print(f"[red]skillweave serve needs {e.name}: pip install 'skillweave\\[app]'[/red]")
            return 2
        return serve_main(args, console)
    if args.command == "inspect":
        if getattr(args, "_missing", False):
            console.print(f"[red]inspect {args.what} is not available in this build[/red]")
            return 2
        try:
            return int(importlib.import_module(args._inspector).main(args) or 0)
        except InvalidInputError as e:  # a bad file the user pointed us at: say which, no traceback
            print(f"error: {e}", file=sys.stderr)
            return 2
    if args.command == "data":
        from skillweave.data import convert

        return convert.main(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())

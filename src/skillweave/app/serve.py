"""``skillweave serve``: argument checks, the non-localhost warning, then the blocking server."""

from __future__ import annotations

import argparse

from rich.console import Console

from skillweave.core.validation import InvalidInputError

from .server import AppConfig, serve
from .teleop import check_task

LOCAL_HOSTS = ("127.0.0.1", "localhost", "::1")


def main(args: argparse.Namespace, console: Console) -> int:
    try:
        check_task(args.task)
    except InvalidInputError as e:
        console.print(f"[red]{e}[/red]")
        return 2
    if not 0 < args.port < 65536:
        console.print(f"[red]--port must be in 1..65535, got {args.port}[/red]")
        return 2
    if args.host not in LOCAL_HOSTS:
        console.print(f"[yellow]warning: serving on {args.host}: anyone who can reach this address can drive the "
                      "robot and read the recordings (there is no authentication)[/yellow]")
    console.print(f"skillweave app on [bold]http://{args.host}:{args.port}/[/bold] (data in {args.data})")
    serve(AppConfig(data_dir=args.data, traces_dir=args.traces, task=args.task), args.host, args.port)
    return 0

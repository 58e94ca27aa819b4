"""``gripforce app``: the interactive tuning page (needs the ``app`` extra)."""

from __future__ import annotations

import argparse
from typing import Any

from gripforce.cli.common import add_log_flags
from gripforce.errors import UsageError

__all__ = ["register"]


def _port(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a port number: {text!r}") from None
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"a port is in [0, 65535], got {v}")
    return v


def _cmd_app(args: argparse.Namespace) -> int:
    try:
        import bokeh  # noqa: F401
    except ModuleNotFoundError:
        raise UsageError("the page needs Bokeh: install it with: pip install 'gripforce[app]'") from None
    from gripforce.app.server import serve
    from gripforce.safeio import check_path_text

    config = check_path_text(args.config, "--config") if args.config is not None else None
    sweep = check_path_text(args.sweep, "--sweep") if args.sweep is not None else None
    serve(host=args.host, port=args.port, config=config, sweep=sweep)
    return 0


def register(sub: Any) -> None:
    p = sub.add_parser("app", help="serve the interactive tuning page in the browser (needs gripforce[app])",
                       description="Serve a local page with a control for every scenario field, controller and "
                                   "estimator gain, live plots, metrics, a sweep's heatmaps, and the export of the "
                                   "setting as a scenario file and a gripforce simulate command line.")
    p.add_argument("--port", type=_port, default=8000, metavar="PORT", help="TCP port (default 8000; 0: any free one)")
    p.add_argument("--host", default="127.0.0.1", metavar="ADDR",
                   help="address to listen on (default 127.0.0.1: this machine only; the page has no login)")
    p.add_argument("--config", metavar="FILE", help="the scenario TOML file the page starts from")
    p.add_argument("--sweep", metavar="DIR", help="a sweep's output directory (gripforce sweep --out) to open in the "
                                                 "robustness view")
    add_log_flags(p)
    p.set_defaults(func=_cmd_app)

"""The Bokeh server of ``gripforce app``: one page per browser session, on 127.0.0.1 unless told otherwise.

Before it listens, the server runs the starting setting once, so that the compiled kernel is loaded (or
compiled, on a first use) before the first page asks for it.

Each page's websocket sends without Nagle's algorithm (``TCP_NODELAY``). Bokeh writes a message as several
websocket frames (header, metadata, content, then a header and a frame per binary buffer) and does not set it:
with Nagle, a frame written while an earlier one waits for its acknowledgement is held back until the browser's
delayed acknowledgement (40 ms on Linux), which stalled the last buffer of nearly every plot update.
"""

from __future__ import annotations

import gc
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from gripforce.app.page import AppConfig, Session
from gripforce.app.run import run_setting
from gripforce.app.setting import Setting
from gripforce.errors import UsageError
from gripforce.scenario import Scenario, load_scenario

__all__ = ["app_config", "serve"]


def _tornado_app(apps: dict[str, Any], origins: list[str]) -> Any:
    """Bokeh's Tornado application for ``apps``, its websockets without Nagle's algorithm (module docstring)."""
    from bokeh.server.tornado import BokehTornado

    class NoDelayTornado(BokehTornado):
        def new_connection(self, protocol: Any, socket: Any, application_context: Any, session: Any) -> Any:
            socket.set_nodelay(True)
            return super().new_connection(protocol, socket, application_context, session)

    return NoDelayTornado(apps, extra_websocket_origins=origins)


def app_config(config: str | None = None, sweep: str | None = None) -> AppConfig:
    """The sessions' starting point: the scenario file ``config`` (else the default scenario) and a sweep."""
    if config:
        path = str(Path(config).expanduser().resolve())
        base = load_scenario(path)
    else:
        path, base = None, Scenario()
    if sweep:
        from gripforce.app.sweepview import SweepView

        SweepView(sweep)  # a bad directory is a usage error now, not a message on the page later
        sweep = str(Path(sweep).expanduser().resolve())
    return AppConfig(setting=Setting(base), config=path, base=base, sweep=sweep)


def serve(*, host: str = "127.0.0.1", port: int = 8000, config: str | None = None, sweep: str | None = None,
          announce: Callable[[str], None] | None = None) -> None:
    """Serve the page until interrupted; ``announce(url)`` is called once it listens (default: print it)."""
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import BaseServer
    from bokeh.server.util import bind_sockets
    from tornado.httpserver import HTTPServer
    from tornado.ioloop import IOLoop

    cfg = app_config(config, sweep)
    run_setting(cfg.setting)  # load or compile the kernel before the first page needs it
    # Loading or compiling the kernel leaves 2-4e5 long-lived objects (numba's and LLVM's); a full collection over
    # them took 50 ms (cache loaded) to 160 ms (compiled) here, and it fell inside a redraw whenever the
    # allocations of one crossed the collector's threshold. Frozen, they are no longer traversed.
    gc.collect()
    gc.freeze()
    try:
        sockets, actual = bind_sockets(host, port)
    except OSError as exc:
        raise UsageError(f"cannot listen on {host}:{port}: {exc.strerror or exc}; choose another --port "
                         f"(0: any free one)") from None
    name = f"[{host}]" if ":" in host else host
    origins = [f"{name}:{actual}"] + ([f"localhost:{actual}"] if host in ("127.0.0.1", "::1", "localhost") else [])
    app = Application(FunctionHandler(lambda doc: Session(doc, cfg)))
    tornado_app = _tornado_app({"/": app}, origins)
    http = HTTPServer(tornado_app)
    http.add_sockets(sockets)
    loop = IOLoop.current()
    server = BaseServer(loop, tornado_app, http)
    server.start()
    url = f"http://{name}:{actual}/"
    (announce or (lambda u: print(f"gripforce app: serving {u} (Ctrl+C stops)", flush=True)))(url)
    try:
        loop.start()
    except KeyboardInterrupt:
        print("gripforce app: stopped", file=sys.stderr)
    finally:
        server.stop()

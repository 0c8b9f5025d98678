"""The teleoperation web app (Starlette, served by uvicorn): a page that shows the rendered
scene and sends the controls, for `dgail demos teleop`.

Every request needs the page's token (`?token=...`, as Jupyter does; the page passes it on):
without it the answer is 403 and nothing is stepped or shown. The server binds 127.0.0.1 unless
told otherwise. All env work runs on the event loop's thread (async endpoints, one at a time), so
the MuJoCo renderer's GL context stays on the thread that made it.
"""

from __future__ import annotations

import asyncio
import secrets
from pathlib import Path

from dgail.errors import DgailError
from dgail.teleop.recording import TeleopRecording

STATIC = Path(__file__).parent / "static"


def make_app(recording: TeleopRecording, token: str, on_finish=None):
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import FileResponse, JSONResponse, Response
    from starlette.routing import Route

    lock = asyncio.Lock()

    def allowed(request: Request) -> bool:
        given = request.query_params.get("token") or request.headers.get("x-dgail-token") or ""
        return secrets.compare_digest(given.encode(), token.encode())

    def guarded(handler):
        async def endpoint(request: Request):
            if not allowed(request):
                return Response("forbidden: this page needs the token printed by "
                                "`dgail demos teleop`\n", status_code=403,
                                media_type="text/plain")
            async with lock:
                try:
                    return await handler(request)
                except DgailError as exc:
                    return JSONResponse({"error": str(exc), **recording.state()}, status_code=400)
        return endpoint

    async def page(request):
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    async def frame(request):
        return Response(recording.frame_png(), media_type="image/png",
                        headers={"Cache-Control": "no-store"})

    async def state(request):
        return JSONResponse(recording.state())

    async def control(request):
        return JSONResponse(recording.control(request.path_params["name"]))

    def action(method):
        async def run(request):
            return JSONResponse(method())
        return run

    async def finish(request):
        path = recording.finish()
        if on_finish is not None:
            on_finish(path)
        return JSONResponse({**recording.state(), "written": str(path), "finished": True})

    routes = [
        Route("/", guarded(page)),
        Route("/frame", guarded(frame)),
        Route("/state", guarded(state)),
        Route("/control/{name}", guarded(control), methods=["POST"]),
        Route("/keep", guarded(action(recording.keep)), methods=["POST"]),
        Route("/discard", guarded(action(recording.discard)), methods=["POST"]),
        Route("/redo", guarded(action(recording.redo)), methods=["POST"]),
        Route("/finish", guarded(finish), methods=["POST"]),
    ]
    return Starlette(routes=routes)


def serve(recording: TeleopRecording, host: str = "127.0.0.1", port: int = 8765,
          token: str | None = None, announce=print) -> None:
    """Serve until Ctrl-C or until the page's Finish has written the file."""
    import uvicorn

    token = token or secrets.token_urlsafe(24)
    server = None

    def finished(path):
        announce(f"wrote {path}")
        server.should_exit = True

    app = make_app(recording, token, on_finish=finished)
    config = uvicorn.Config(app, host=host, port=port, log_level="warning", access_log=False)
    server = uvicorn.Server(config)
    shown = "127.0.0.1" if host in ("127.0.0.1", "localhost") else host
    announce(f"open http://{shown}:{port}/?token={token}")
    server.run()

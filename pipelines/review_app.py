"""The review page for operators: ``skillbank review serve`` (127.0.0.1 by default).

A small Starlette app over SKILLBANK_HOME, no build step: the pages are plain HTML with a
little JavaScript drawing SVG (pipelines/review_page/). It reads the lake and writes
decision files through ``skillbank.review.Review``, so a decision made here is checked and
stored exactly as one made with ``skillbank review``; the annotation sensor takes it in.

/                     the queue of recordings waiting for review
/recording/{id}       one recording: the TCP path, the channels with draggable cuts, a
                      choice of skill per segment, the library's templates, save
/library              the skills, their templates, how many segments were recognised as each
/api/recording/{id}   what the recording page draws (JSON)
/api/decision         POST a decision (JSON): 200 with the file written, or 400 with the reason
/api/status/{id}      the review status, and whether the model was re-trained since
/template/{id}.png    a template seen from above and from the side
"""

from __future__ import annotations

import html
import io
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import ValidationError
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from skillbank.annotations import Decision, DecisionError, SegmentDecision, UnknownRecording
from skillbank.home import Home
from skillbank.io import read_table
from skillbank.library import CHANNELS
from skillbank.model_store import ModelError, current_version
from skillbank.recordings.registry import KEY_PATTERN
from skillbank.review import Review, default_reviewer

PAGES = Path(__file__).with_name("review_page")
MAX_POINTS = 600  # samples drawn per channel: enough for the eye, light for the browser


def _page(name: str, **values) -> HTMLResponse:
    text = (PAGES / name).read_text()
    for key, value in values.items():
        text = text.replace("{{" + key + "}}", value)
    return HTMLResponse(text)


def _known(recording_id: str) -> str:
    if not KEY_PATTERN.match(recording_id) or ".." in recording_id:
        raise DecisionError(f"{recording_id!r} is not a recording id")
    return recording_id


def _cross_site(request: Request) -> str:
    """Why a POST may come from another site's page, or "". A JSON content type makes a
    browser ask first (CORS preflight), which this app never grants; an Origin other than
    the page's own is refused outright."""
    if request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
        return "decisions are posted as application/json"
    origin = request.headers.get("origin")
    if origin and origin.split("://", 1)[-1] != request.headers.get("host", ""):
        return f"a decision from another site ({origin}) is refused"
    return ""


LOOPBACK_NAMES = ["127.0.0.1", "localhost", "::1", "[::1]"]


def create_app(home: Home, allowed_hosts: list[str] | None = None) -> Starlette:
    """``allowed_hosts``: Host headers answered (a page on localhost refuses other names, so
    a web site that rebinds its DNS name to 127.0.0.1 cannot read it); None answers all."""
    review = Review(home)

    def model_version() -> str:
        try:
            return current_version(home.models, "skill_classifier")
        except ModelError:
            return ""

    async def queue(request: Request):
        rows = review.queue(everything=request.query_params.get("all") == "1")
        body = "".join(
            f'<tr><td><a href="/recording/{html.escape(r["recording_id"])}">{html.escape(r["recording_id"])}</a></td>'
            f'<td class="status {r["status"].replace(" ", "-")}">{html.escape(r["status"])}</td>'
            f'<td>{html.escape(" | ".join(r["skills"]))}</td>'
            f'<td>{"&#9888; " + str(r["flagged_new"]) if r["flagged_new"] else ""}</td>'
            f'<td>{html.escape(r["recorded"][:19])}</td></tr>' for r in rows)
        empty = '<p class="empty">Nothing to review.</p>' if not rows else ""
        return _page("queue.html", rows=body, empty=empty, count=str(len(rows)))

    async def recording(request: Request):
        rid = _known(request.path_params["id"])
        return _page("recording.html", recording_id=html.escape(rid), reviewer=html.escape(default_reviewer()))

    async def recording_data(request: Request):
        rid = _known(request.path_params["id"])
        shown = review.show(rid)
        table = read_table(home.lake / "preprocessed" / f"{rid}.parquet")
        step = max(1, len(table) // MAX_POINTS)
        sampled = table.iloc[::step]
        shown.update(t=sampled["t"].round(3).tolist(), **{c: (1000 * sampled[c]).round(1).tolist() for c in CHANNELS},
                     templates=_template_ids(home), model_now=model_version())
        return JSONResponse(shown)

    async def decide(request: Request):
        refusal = _cross_site(request)
        if refusal:
            return JSONResponse({"error": refusal}, status_code=403)
        try:
            body = await request.json()
            decision = Decision(recording_id=_known(str(body.get("recording_id", ""))), proposal_id=str(body.get("proposal_id", "")),
                                reviewer=str(body.get("reviewer", "")).strip(), decided_at=datetime.now(timezone.utc),
                                change_points_s=[float(c) for c in body.get("change_points_s", [])],
                                segments=[SegmentDecision(**s) for s in body.get("segments", [])], note=str(body.get("note", "")))
            path = review.submit(decision)
        except DecisionError as exc:
            return JSONResponse({"error": str(exc)}, status_code=400)
        except (ValidationError, ValueError, TypeError) as exc:
            return JSONResponse({"error": f"the decision is not complete: {exc}"}, status_code=400)
        return JSONResponse({"written": str(path), "status": review.status(decision.recording_id)})

    async def status(request: Request):
        rid = _known(request.path_params["id"])
        now = review.status(rid)
        latest = review.folders.latest(rid)
        return JSONResponse({"status": now, "model_now": model_version(),
                             "kept": latest[1]["sha256"][:16] if latest else "",
                             "decided_at": latest[0].decided_at.isoformat() if latest else ""})

    async def library(request: Request):
        lib = _library_table(home)
        recognised = _recognised_counts(home)
        rows = []
        for skill, group in lib.groupby("skill", sort=True):
            pictures = "".join(f'<img src="/template/{html.escape(t)}.png" alt="{html.escape(t)}" title="{html.escape(t)}">'
                               for t in group["template_id"])
            sources = ", ".join(sorted(set(group["source"])))
            rows.append(f'<tr><td class="skill">{html.escape(skill)}</td><td>{len(group)}</td><td>{recognised.get(skill, 0)}</td>'
                        f'<td>{html.escape(sources)}</td><td class="pictures">{pictures}</td></tr>')
        return _page("library.html", rows="".join(rows), count=str(lib["skill"].nunique() if len(lib) else 0))

    async def template_png(request: Request):
        from skillbank.plots import template_figure

        template_id = request.path_params["id"]
        lib = _library_table(home)
        row = lib[lib["template_id"] == template_id]
        if row.empty:
            return Response(status_code=404)
        row = row.iloc[0]
        return Response(template_figure(np.column_stack([row[c] for c in CHANNELS]), row["skill"]), media_type="image/png")

    async def static(request: Request):
        name = request.path_params["name"]
        if name not in ("review.css", "recording.js"):
            return Response(status_code=404)
        media = "text/css" if name.endswith(".css") else "text/javascript"
        return Response((PAGES / name).read_text(), media_type=media)

    async def refused(request: Request, exc: DecisionError):
        return JSONResponse({"error": str(exc)}, status_code=404 if isinstance(exc, UnknownRecording) else 400)

    middleware = [Middleware(TrustedHostMiddleware, allowed_hosts=allowed_hosts)] if allowed_hosts else []
    return Starlette(middleware=middleware, exception_handlers={DecisionError: refused}, routes=[
        Route("/", queue), Route("/recording/{id}", recording), Route("/library", library),
        Route("/api/recording/{id}", recording_data), Route("/api/decision", decide, methods=["POST"]),
        Route("/api/status/{id}", status), Route("/template/{id}.png", template_png), Route("/static/{name}", static),
    ])


def _library_table(home: Home) -> pd.DataFrame:
    path = home.lake / "skill_library.parquet"
    return read_table(path) if path.exists() else pd.DataFrame(columns=["template_id", "skill", "source", *CHANNELS])


def _template_ids(home: Home) -> dict[str, str]:
    """One template per skill to compare against (the first)."""
    lib = _library_table(home)
    return {str(s): str(g["template_id"].iloc[0]) for s, g in lib.groupby("skill")} if len(lib) else {}


def _recognised_counts(home: Home) -> dict[str, int]:
    """How many proposed segments of all recordings were recognised as each skill."""
    files = sorted((home.lake / "segment_predictions").glob("*.parquet"))
    if not files:
        return {}
    skills = pd.concat([read_table(f, columns=["skill"]) for f in files])["skill"]
    return {str(k): int(v) for k, v in skills.value_counts().items()}


def serve(home: Home, host: str = "127.0.0.1", port: int = 8080) -> None:
    import uvicorn

    allowed = LOOPBACK_NAMES if host in LOOPBACK_NAMES else None  # bound elsewhere on purpose: the operator's call
    uvicorn.run(create_app(home, allowed), host=host, port=port, log_level="warning")

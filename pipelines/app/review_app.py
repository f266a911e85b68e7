"""The review page for operators: ``skillbank review serve`` (127.0.0.1 by default).

A small Starlette app over SKILLBANK_HOME, no build step: the pages are plain HTML with a
little JavaScript drawing SVG (pipelines/app/review_page/). It reads the lake and writes
decision files through ``skillbank.review.queue.Review``, so a decision made here is checked and
stored exactly as one made with ``skillbank review``; the annotation sensor takes it in.

/                     the queue of recordings waiting for review, the most useful answer
                      first; ?flagged=1, ?uncertain=1, ?kind=task|skill filter it
/recording/{id}       one recording: the TCP path, the channels with draggable cuts, a
                      choice of skill per segment, the library's templates, save
/library              the skills, their templates, how many segments were recognised as each
/api/recording/{id}   what the recording page draws (JSON)
/api/decision         POST a decision (JSON): 200 with the file written, or 4xx with the reason
/api/status/{id}      the review status, and whether the model was re-trained since
/api/confirm-unflagged POST {"reviewer": NAME}: every unflagged single skill confirmed, each
                      as its own decision; 200 with the confirmed and the refused (and why)
/template/{id}.png    a template seen from above and from the side (the id URL-encoded: it may hold "#")
/execution/{id}.png   the recording's task program as executed on the simulated FR3, over
                      the demonstrated path (shown on its recording page once executed)

Labels in the lake are data, never markup: a skill name may come from a table written before
names were checked. The server-rendered pages escape every value in one place (``_html``),
recording.js writes text only (textContent), and every answer carries a Content-Security-
Policy without inline script or style, so markup that slipped through would still not run.
"""

from __future__ import annotations

import html
import json
import logging
import re
from datetime import UTC, datetime
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pandas as pd
from pydantic import ValidationError
from starlette.applications import Starlette
from starlette.middleware import Middleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route

from skillbank.home import Home
from skillbank.io import read_table
from skillbank.lake import (
    PREPROCESSED,
    PROGRAM_EXECUTIONS,
    SEGMENT_PREDICTIONS,
    SKILL_LIBRARY,
    figure_path,
    recording_tables,
    table_path,
)
from skillbank.learning.library import CHANNELS
from skillbank.learning.model_store import ModelError, current_version
from skillbank.names import KEY_PATTERN
from skillbank.review.decisions import Decision, DecisionError, UnknownRecording
from skillbank.review.links import dagster_partition_url
from skillbank.review.promotions import refusal_line
from skillbank.review.queue import Review, batch_confirmable, calibration_line, filter_queue, model_calibration
from skillbank.review.tables import current_proposal

PAGES = Path(__file__).with_name("review_page")
MAX_POINTS = 600  # samples drawn per channel: enough for the eye, light for the browser
MAX_CUTS = 100  # change points /api/read reads at once: far more than a person draws
MAX_BODY_BYTES = 2**20  # a decision is a few kB; a body larger than this is refused unread (413)
SECURITY_HEADERS = [
    (
        b"content-security-policy",
        b"default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
        b"object-src 'none'; base-uri 'none'; frame-ancestors 'none'; form-action 'self'",
    ),
    (b"x-content-type-options", b"nosniff"),
]


class Markup(str):
    """HTML made by ``_tag``: its text and attribute values are escaped already."""


def _html(value) -> Markup:
    """The one place a value becomes HTML: markup made by ``_tag`` stays, anything else is escaped."""
    return value if isinstance(value, Markup) else Markup(html.escape(str(value), quote=True))


VOID = {"img", "input", "br"}


def _tag(name: str, *children, **attrs) -> Markup:
    """An element; ``class_`` gives class, ``data_x`` data-x. Children and attribute values are escaped by ``_html``."""
    attributes = "".join(f' {k.rstrip("_").replace("_", "-")}="{_html(v)}"' for k, v in attrs.items())
    inner = "" if name in VOID else "".join(_html(c) for c in children) + f"</{name}>"
    return Markup(f"<{name}{attributes}>{inner}")


def _url(*parts: str) -> str:
    """A path of this app with each part URL-encoded (template ids hold "#")."""
    return "/" + "/".join(quote(p, safe="") for p in parts)


def _page(name: str, **values) -> HTMLResponse:
    """A page of review_page/ with each {{key}} replaced, in one pass (a value holding "{{...}}"
    stays as it is)."""
    text = (PAGES / name).read_text()
    return HTMLResponse(re.sub(r"\{\{(\w+)\}\}", lambda m: _html(values[m.group(1)]), text))


def _error(message: str, status: int) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


def _known(recording_id: str) -> str:
    if not KEY_PATTERN.match(recording_id) or ".." in recording_id:
        raise DecisionError(f"{recording_id!r} is not a recording id")
    return recording_id


class BodyTooLarge(Exception):
    pass


async def _body(request: Request) -> bytes:
    """The request body, read as it arrives: one announced or growing past MAX_BODY_BYTES is
    refused before it fills the memory."""
    announced = request.headers.get("content-length", "")
    if announced.isdigit() and int(announced) > MAX_BODY_BYTES:
        raise BodyTooLarge
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > MAX_BODY_BYTES:
            raise BodyTooLarge
    return bytes(body)


JSON_KINDS = {
    list: "a list",
    str: "a string",
    int: "a number",
    float: "a number",
    bool: "true or false",
    type(None): "null",
}


def _decision_of(raw: bytes) -> Decision:
    """A Decision from a posted body (the server sets decided_at); DecisionError says what is wrong."""
    try:
        body = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise DecisionError("the decision is not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise DecisionError(f"the decision is not JSON ({exc})") from None
    if not isinstance(body, dict):
        raise DecisionError(f"a decision is a JSON object, not {JSON_KINDS.get(type(body), type(body).__name__)}")
    fields = {
        "recording_id": _known(str(body.get("recording_id", ""))),
        "proposal_id": str(body.get("proposal_id", "")),
        "reviewer": str(body.get("reviewer", "")).strip(),
        "decided_at": datetime.now(UTC),
        "change_points_s": body.get("change_points_s", []),
        "segments": body.get("segments", []),
        "note": str(body.get("note", "")),
    }
    try:
        return Decision.model_validate(fields)
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(map(str, e['loc'])) or 'decision'}: {e['msg']}" for e in exc.errors())
        raise DecisionError(f"the decision is not complete: {problems}") from None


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


class SecurityHeaders:
    """Adds SECURITY_HEADERS to every answer, errors included (it wraps the whole app)."""

    def __init__(self, app):
        self.app = app

    async def __call__(self, scope, receive, send):
        async def send_with_headers(message):
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", []), *SECURITY_HEADERS]}
            await send(message)

        await self.app(scope, receive, send_with_headers if scope["type"] == "http" else send)


def create_app(home: Home, allowed_hosts: list[str] | None = None) -> SecurityHeaders:
    """``allowed_hosts``: Host headers answered (a page on localhost refuses other names, so
    a web site that rebinds its DNS name to 127.0.0.1 cannot read it); None answers all."""
    review = Review(home)

    async def static(request: Request):
        name = request.path_params["name"]
        if name not in ("review.css", "page.js", "recording.js", "queue.js"):
            return Response(status_code=404)
        media = "text/css" if name.endswith(".css") else "text/javascript"
        return Response((PAGES / name).read_text(), media_type=media)

    async def refused(request: Request, exc: Exception):  # a DecisionError: the one it handles
        return _error(str(exc), 404 if isinstance(exc, UnknownRecording) else 400)

    middleware = [Middleware(TrustedHostMiddleware, allowed_hosts=allowed_hosts)] if allowed_hosts else []
    return SecurityHeaders(
        Starlette(
            middleware=middleware,
            exception_handlers={DecisionError: refused},
            routes=[
                *_review_pages(home, review),
                *_recording_api(home, review),
                *_reading_api(review),
                *_batch_api(review),
                *_library_pages(home),
                Route("/static/{name}", static),
            ],
        )
    )


def _queue_row(r: dict) -> Markup:
    return _tag(
        "tr",
        _tag("td", _tag("a", r["recording_id"], href=_url("recording", r["recording_id"]))),
        _tag("td", r["status"], class_="status " + r["status"].replace(" ", "-")),
        _tag("td", r["confidence"], class_="confidence " + r["confidence"].replace(" ", "-")),
        _tag("td", r["reason"], class_="reason"),
        _tag("td", " | ".join(map(str, r["skills"]))),
        _tag("td", r["kind"]),
        _tag("td", r["recorded"][:19]),
        data_recording=r["recording_id"],
    )


def _filter_form(query) -> Markup:
    """The queue's filters as a form that reloads the page with them as query parameters."""

    def box(name: str, text: str) -> Markup:
        checked = {"checked": "checked"} if query.get(name) == "1" else {}
        return _tag("label", _tag("input", type="checkbox", name_=name, value="1", id=f"only-{name}", **checked), text)

    kind = query.get("kind", "")
    options = [
        _tag("option", text, value=value, **({"selected": "selected"} if value == kind else {}))
        for value, text in (("", "tasks and single skills"), ("task", "tasks only"), ("skill", "single skills only"))
    ]
    everything = [_tag("input", type="hidden", name_="all", value="1")] if query.get("all") == "1" else []
    return _tag(
        "form",
        box("flagged", "flagged new"),
        box("uncertain", "uncertain"),
        _tag("select", *options, name_="kind", id="only-kind"),
        *everything,
        _tag("button", "Filter", type="submit", id="filter"),
        method="get",
        action="/",
        id="filters",
        class_="actions",
    )


def _review_pages(home: Home, review: Review) -> list[Route]:
    """The queue of recordings to review (/) and the page of one recording."""

    async def queue(request: Request):
        query = request.query_params
        everything = review.queue(everything=query.get("all") == "1")
        rows = filter_queue(
            everything, query.get("flagged") == "1", query.get("uncertain") == "1", query.get("kind", "")
        )
        empty = _tag("p", "Nothing to review.", class_="empty") if not rows else ""
        refused = refusal_line(home.models, home.annotations)  # the proposals are not the newest model's
        return _page(
            "queue.html",
            gate=_tag("p", refused, class_="gate-refused", id="gate") if refused else "",
            rows=Markup("".join(map(_queue_row, rows))),
            empty=empty,
            count=len(rows),
            filters=_filter_form(query),
            batchable=sum(map(batch_confirmable, everything)),
        )

    def calibrated(recording_id: str) -> str:
        """What the model of the recording's proposal was calibrated to, in words ("" without a proposal)."""
        try:
            proposal, _ = current_proposal(home.lake, recording_id)
        except DecisionError:  # the page says so itself when it loads the proposal
            return ""
        model = model_calibration(home.models, str(proposal["model_version"]))
        return f"Model {model['version'] or '(unknown)'}: {calibration_line(model)}."

    async def recording(request: Request):
        rid = _known(request.path_params["id"])
        return _page(
            "recording.html",
            recording_id=rid,
            model=calibrated(rid),
            dagster=dagster_partition_url(rid),
            execution=_execution_section(home, rid),
        )

    async def execution_png(request: Request):
        rid = _known(request.path_params["id"])
        figure = figure_path(home.lake, PROGRAM_EXECUTIONS, rid)
        if not figure.exists():
            return _error("no execution of this recording's task program", 404)
        return Response(figure.read_bytes(), media_type="image/png")

    return [Route("/", queue), Route("/recording/{id}", recording), Route("/execution/{id}.png", execution_png)]


def _execution_section(home: Home, recording_id: str) -> Markup | str:
    """What became of the recording's confirmed task program on the simulated FR3: the
    executed path over the demonstrated one, how closely it was tracked and what the models
    read in it; why it was refused; nothing when it was never executed."""
    table = table_path(home.lake, PROGRAM_EXECUTIONS, recording_id)
    rows = read_table(table) if table.exists() else None
    if rows is None or rows.empty:
        return ""
    row = rows.iloc[0]
    heading = _tag("h2", "Its task program, executed on the simulated FR3")
    if not row["executed"]:
        refused = _tag("p", f"Not executed: {row['problem']}", class_="execution-refused", id="execution")
        return Markup(heading + refused)
    taught = "the skills taught" if row["same_sequence"] else "NOT the skills taught"
    said = (
        f"[{row['skills'].replace(',', ', ')}] in {row['duration_s']:.1f} s: tracking RMS "
        f"{row['tracking_rms_mm']:.2f} mm, {row['path_distance_mm']:.1f} mm from the demonstrated path on "
        f"average; read back as [{row['read_back'].replace(',', ', ')}] ({taught})."
    )
    picture = _tag("img", src=_url("execution", f"{recording_id}.png"), alt=f"{recording_id} executed")
    return Markup(heading + _tag("p", said, id="execution") + _tag("div", picture, class_="panel execution"))


def _recording_api(home: Home, review: Review) -> list[Route]:
    """What the recording page reads and posts (JSON): its data, a decision, the status."""

    async def recording_data(request: Request):
        rid = _known(request.path_params["id"])
        shown = review.show(rid)
        preprocessed = table_path(home.lake, PREPROCESSED, rid)
        if not preprocessed.exists():
            raise UnknownRecording(f"{rid}: no preprocessed table for recording {rid}")
        table = read_table(preprocessed)
        step = max(1, len(table) // MAX_POINTS)
        sampled = table.iloc[::step]
        shown.pop("figure", None)  # a path in the home: the page does not need it
        shown.update(
            t=sampled["t"].round(3).tolist(),
            **{c: (1000 * sampled[c]).round(1).tolist() for c in CHANNELS},
            templates=_template_ids(home),
            model_now=_model_version(home),
        )
        return JSONResponse(shown)

    async def decide(request: Request):
        refusal = _cross_site(request)
        if refusal:
            return _error(refusal, 403)
        try:
            decision = _decision_of(await _body(request))
        except BodyTooLarge:
            return _error(f"a decision is at most {MAX_BODY_BYTES} bytes", 413)
        path = review.submit(decision)  # a DecisionError goes to ``refused``
        # the file's place in the home, never the home's own path (the page may be seen by others)
        return JSONResponse(
            {"written": path.relative_to(home.root).as_posix(), "status": review.status(decision.recording_id)}
        )

    async def status(request: Request):
        rid = _known(request.path_params["id"])
        now = review.status(rid)
        latest = review.folders.latest(rid)
        return JSONResponse(
            {
                "status": now,
                "model_now": _model_version(home),
                "kept": latest[1]["sha256"][:16] if latest else "",
                "decided_at": latest[0].decided_at.isoformat() if latest else "",
            }
        )

    return [
        Route("/api/recording/{id}", recording_data),
        Route("/api/decision", decide, methods=["POST"]),
        Route("/api/status/{id}", status),
    ]


def _reading_api(review: Review) -> list[Route]:
    """The recording page's reading of segments between other cuts than the proposal's (JSON)."""

    async def read(request: Request):
        # the segments between the page's cuts as the proposal's model reads them (nothing written)
        rid = _known(request.path_params["id"])
        given = request.query_params.get("cuts", "")
        try:
            cuts = [float(c) for c in given.split(",") if c.strip()]
        except ValueError:
            raise DecisionError(f"{rid}: the change points must be numbers, comma-separated") from None
        if len(cuts) > MAX_CUTS:
            raise DecisionError(f"{rid}: at most {MAX_CUTS} change points are read at once")
        return JSONResponse({"segments": review.read(rid, cuts)})

    return [Route("/api/read/{id}", read)]


def _batch_api(review: Review) -> list[Route]:
    """The queue page's "confirm every unflagged single skill" (JSON)."""

    async def confirm_unflagged(request: Request):
        refusal = _cross_site(request)
        if refusal:
            return _error(refusal, 403)
        try:
            body = json.loads((await _body(request)).decode("utf-8"))
        except BodyTooLarge:
            return _error(f"a request is at most {MAX_BODY_BYTES} bytes", 413)
        except (UnicodeDecodeError, json.JSONDecodeError):
            return _error("the request is not JSON text", 400)
        reviewer = str(body.get("reviewer", "")).strip() if isinstance(body, dict) else ""
        if not reviewer:  # never the server's $SKILLBANK_REVIEWER: the person at this browser
            return _error("enter your name: every decision records who made it", 400)
        return JSONResponse(review.confirm_unflagged(reviewer))  # a bad name: a DecisionError, 400

    return [Route("/api/confirm-unflagged", confirm_unflagged, methods=["POST"])]


def _library_pages(home: Home) -> list[Route]:
    """The library (its skills and templates) and a template's picture."""

    async def library(request: Request):
        lib = _library_table(home)
        recognised = _recognised_counts(home)
        rows = []
        for skill, group in lib.groupby("skill", sort=True):
            pictures = [
                _tag("img", src=_url("template", f"{t}.png"), alt=t, title=t) for t in map(str, group["template_id"])
            ]
            sources = ", ".join(sorted(set(map(str, group["source"]))))
            rows.append(
                _tag(
                    "tr",
                    _tag("td", skill, class_="skill"),
                    _tag("td", len(group)),
                    _tag("td", recognised.get(skill, 0)),
                    _tag("td", sources),
                    _tag("td", *pictures, class_="pictures"),
                )
            )
        return _page("library.html", rows=Markup("".join(rows)), count=lib["skill"].nunique() if len(lib) else 0)

    async def template_png(request: Request):
        from skillbank.plots import template_figure

        template_id = request.path_params["id"]  # decoded from the URL by the server
        lib = _library_table(home)
        row = lib[lib["template_id"] == template_id]
        if row.empty:
            return _error("no such template", 404)
        row = row.iloc[0]
        return Response(
            template_figure(np.column_stack([row[c] for c in CHANNELS]), row["skill"]), media_type="image/png"
        )

    return [Route("/library", library), Route("/template/{id:path}.png", template_png)]


def _model_version(home: Home) -> str:
    """The current classifier's version, or "" (unknown) when none is stored or its pointer
    is broken: the page works without it."""
    try:
        return str(current_version(home.models, "skill_classifier"))
    except (ModelError, OSError, ValueError, KeyError, TypeError):
        return ""


def _library_table(home: Home) -> pd.DataFrame:
    path = table_path(home.lake, SKILL_LIBRARY)
    return read_table(path) if path.exists() else pd.DataFrame(columns=["template_id", "skill", "source", *CHANNELS])


def _template_ids(home: Home) -> dict[str, str]:
    """One template per skill to compare against (the first)."""
    lib = _library_table(home)
    return {str(s): str(g["template_id"].iloc[0]) for s, g in lib.groupby("skill")} if len(lib) else {}


def _recognised_counts(home: Home) -> dict[str, int]:
    """How many proposed segments of all recordings were recognised as each skill."""
    files = recording_tables(home.lake, SEGMENT_PREDICTIONS)
    if not files:
        return {}
    skills = pd.concat([read_table(f, columns=["skill"]) for f in files])["skill"]
    return {str(k): int(v) for k, v in skills.value_counts().items()}


def serve(home: Home, host: str = "127.0.0.1", port: int = 8080) -> None:
    import uvicorn

    allowed = LOOPBACK_NAMES if host in LOOPBACK_NAMES else None  # bound elsewhere on purpose: the operator's call
    app = create_app(home, allowed)
    warm_up(home)
    uvicorn.run(app, host=host, port=port, log_level="warning")


def warm_up(home: Home) -> None:
    """Build the queue once before listening: the first one imports what grouping alike
    segments needs and loads its compiled distance (seconds on a busy machine), and the
    page answers one request at a time, so browsers that give up and ask again would
    otherwise wait behind each other's first queue."""
    try:
        Review(home).queue()
    except Exception as error:  # the page shows what is wrong when it is asked; it still starts
        logging.getLogger(__name__).warning("the review queue could not be read yet: %s", error)

"""Security review, as tests: pages bind to localhost, a web site cannot post decisions or
read the review page through DNS rebinding, no stored path escapes the home, models load
without running code (tests/test_rocket.py), and a decision names its reviewer."""

import json
import urllib.error
import urllib.request

import pandas as pd
import pytest
from conftest import serving
from test_annotations import REC, decision
from test_review_page import make_home

from pipelines.app.cli import build_parser
from pipelines.app.review_app import LOOPBACK_NAMES, create_app
from skillbank.recordings.registry import Registry
from skillbank.review.decisions import DecisionError, parse_decision


def test_every_server_binds_to_localhost_unless_told_otherwise():
    parser = build_parser()
    assert parser.parse_args(["ui"]).host == "127.0.0.1"
    assert parser.parse_args(["review", "serve"]).host == "127.0.0.1"


def _call(url, path, body=None, headers=None):
    """(status, parsed JSON or text) of a request to the page, errors included."""
    data = body.encode() if isinstance(body, str) else body
    request = urllib.request.Request(
        url + path, data=data, headers=headers or {}, method="POST" if data is not None else "GET"
    )
    try:
        with urllib.request.urlopen(request, timeout=10) as answer:
            status, text = answer.status, answer.read().decode()
    except urllib.error.HTTPError as error:
        status, text = error.code, error.read().decode()
    try:
        return status, json.loads(text)
    except ValueError:
        return status, text


@pytest.fixture
def page(home):
    """The review page's small lake (tests/test_review_page.py) served on localhost."""
    make_home(home.root)
    proposal = pd.read_parquet(home.lake / "segment_proposals" / f"{REC}.parquet").iloc[0].to_dict()
    with serving(create_app(home, LOOPBACK_NAMES)) as url:
        yield url, proposal, home


def test_a_decision_cannot_be_posted_from_another_site(page):
    url, proposal, home = page
    body = decision(proposal).model_dump_json()
    host = url.split("://")[1]
    # what a form or a no-cors fetch of another site can send without asking first: refused
    status, answer = _call(url, "/api/decision", body, {"Content-Type": "text/plain"})
    assert status == 403 and "application/json" in answer["error"]
    status, answer = _call(
        url, "/api/decision", body, {"Content-Type": "application/json", "Origin": "http://evil.example"}
    )
    assert status == 403 and "another site" in answer["error"]
    assert not (home.annotations / "inbox").exists()  # nothing written
    status, answer = _call(url, "/api/decision", body, {"Content-Type": "application/json", "Origin": f"http://{host}"})
    assert status == 200, answer
    assert len(list((home.annotations / "inbox").iterdir())) == 1


def test_the_batch_confirm_cannot_be_posted_from_another_site_or_without_a_name(page):
    url, _, home = page
    body = json.dumps({"reviewer": "mallory"})
    status, answer = _call(url, "/api/confirm-unflagged", body, {"Content-Type": "text/plain"})
    assert status == 403 and "application/json" in answer["error"]
    status, answer = _call(
        url, "/api/confirm-unflagged", body, {"Content-Type": "application/json", "Origin": "http://evil.example"}
    )
    assert status == 403 and "another site" in answer["error"]
    for nameless in ("{}", '{"reviewer": "  "}', "[]"):  # never the server's login name or $SKILLBANK_REVIEWER
        status, answer = _call(url, "/api/confirm-unflagged", nameless, {"Content-Type": "application/json"})
        assert status == 400 and "enter your name" in answer["error"], answer
    status, answer = _call(url, "/api/confirm-unflagged", '{"reviewer": "<b>"}', {"Content-Type": "application/json"})
    assert status == 400 and "not a reviewer's name" in answer["error"]
    assert not (home.annotations / "inbox").exists()  # nothing written
    status, answer = _call(url, "/api/confirm-unflagged", body, {"Content-Type": "application/json"})
    assert status == 200 and answer == {"reviewer": "mallory", "confirmed": [], "refused": []}  # a task: not batched


def test_the_page_answers_only_to_its_localhost_names(page):
    url, _, _ = page
    port = url.rsplit(":", 1)[1]
    assert _call(url, "/")[0] == 200
    assert _call(url, "/", headers={"Host": f"localhost:{port}"})[0] == 200
    assert _call(url, "/", headers={"Host": f"rebound.evil.example:{port}"})[0] == 400  # DNS rebinding


@pytest.mark.parametrize("bad", ["..%2F..%2Fetc", "..", "a%2Fb", "%2e%2e", "x" * 65, "ok%00"])
def test_ids_from_the_outside_never_become_paths(page, bad):
    url, _, home = page
    status, answer = _call(url, f"/api/recording/{bad}")
    assert status in (400, 404), answer
    assert str(home.root) not in str(answer) and "Traceback" not in str(answer)


def test_a_hand_edited_registry_cannot_point_outside_the_home(home, tmp_path):
    outside = tmp_path / "secret.mcap"
    outside.write_bytes(b"not yours")
    (home.root / "registry.json").write_text(
        json.dumps(
            {
                "../secret.mcap": {"key": "secret", "sha256": "0", "size": 9, "mtime_ns": 0},
                str(outside): {"key": "absolute", "sha256": "0", "size": 9, "mtime_ns": 0},
                "inbox/../../secret.mcap": {"key": "dotted", "sha256": "0", "size": 9, "mtime_ns": 0},
                "raw/x/ok.mcap": {"key": "../escape", "sha256": "0", "size": 9, "mtime_ns": 0},
                "raw/x/fine.mcap": {"key": "fine", "sha256": "0", "size": 9, "mtime_ns": 0},
            }
        )
    )
    assert Registry(home).recordings() == {"fine": home.root / "raw" / "x" / "fine.mcap"}


def test_a_decision_names_its_reviewer(page):
    _, proposal, _ = page
    text = json.loads(decision(proposal).model_dump_json())
    for reviewer in (None, "", "   ", "a" * 200, "anna; rm -rf /"):
        if reviewer is None:
            text.pop("reviewer", None)
        else:
            text["reviewer"] = reviewer
        with pytest.raises(DecisionError, match="reviewer"):
            parse_decision(json.dumps(text).encode(), "d.json")


def _headers(url, path, method="GET", body=None, headers=None):
    """(status, headers, text) of a request, errors included."""
    request = urllib.request.Request(url + path, data=body, headers=headers or {}, method=method)
    try:
        with urllib.request.urlopen(request, timeout=10) as answer:
            return answer.status, answer.headers, answer.read().decode(errors="replace")
    except urllib.error.HTTPError as error:
        return error.code, error.headers, error.read().decode(errors="replace")


def test_every_answer_forbids_inline_script_and_sniffing(page):
    url, _, _ = page
    port = url.rsplit(":", 1)[1]
    for path, headers in (
        ("/", {}),
        ("/library", {}),
        ("/recording/demo-task-01", {}),
        ("/api/recording/demo-task-01", {}),
        ("/api/status/demo-task-01", {}),
        ("/static/recording.js", {}),
        ("/static/page.js", {}),
        ("/static/queue.js", {}),
        ("/api/recording/nobody-01", {}),
        ("/no/such/page", {}),
        ("/", {"Host": f"rebound.evil.example:{port}"}),
    ):
        status, answer, _ = _headers(url, path, headers=headers)
        policy = answer.get("Content-Security-Policy", "")
        assert "script-src 'self'" in policy and "object-src 'none'" in policy and "frame-ancestors 'none'" in policy, (
            path,
            status,
        )
        assert "unsafe-inline" not in policy and answer.get("X-Content-Type-Options") == "nosniff", path


def test_the_pages_hold_no_inline_script_handlers_or_styles(page):
    from html.parser import HTMLParser

    from pipelines.app.review_app import PAGES

    class Inline(HTMLParser):
        found: list = []

        def handle_starttag(self, tag, attrs):
            names = {k for k, _ in attrs}
            if tag == "script" and "src" not in names:
                self.found.append("an inline <script>")
            self.found += [f"<{tag} {k}=...>" for k in names if k.startswith("on") or k == "style"]

        def handle_data(self, data):
            if "javascript:" in data.lower():
                self.found.append("javascript: URL")

    url, _, _ = page
    texts = [p.read_text() for p in PAGES.glob("*.html")]
    texts += [_headers(url, p)[2] for p in ("/", "/?all=1", "/library", "/recording/demo-task-01")]
    for text in texts:
        parser = Inline()
        parser.found = []
        parser.feed(text)
        assert parser.found == [], parser.found
    for script in (p.read_text() for p in PAGES.glob("*.js")):
        assert "innerHTML" not in script and "insertAdjacentHTML" not in script and "outerHTML" not in script


@pytest.mark.parametrize(
    "body, problem",
    [
        (b"[]", "a JSON object"),
        (b'"decide"', "a JSON object"),
        (b"42", "a JSON object"),
        (b"null", "a JSON object"),
        (b"{not json", "not JSON"),
        (b'{"note": "\xff\xfe"}', "not UTF-8"),
        (b"", "not JSON"),
        (b'{"recording_id": "demo-task-01", "segments": "abc"}', "not complete"),
    ],
)
def test_a_decision_that_is_no_json_object_is_refused_with_a_reason(page, body, problem):
    url, _, home = page
    status, answer = _call(url, "/api/decision", body, {"Content-Type": "application/json"})
    assert status == 400 and problem in answer["error"], answer
    assert not (home.annotations / "inbox").exists()


def test_an_oversized_decision_is_refused_without_reading_it(page):
    import http.client

    from pipelines.app.review_app import MAX_BODY_BYTES

    url, _, home = page
    host, port = url.split("://")[1].split(":")
    # announced too long: answered at once, though only a little of the 500 MiB ever comes
    connection = http.client.HTTPConnection(host, int(port), timeout=10)
    connection.putrequest("POST", "/api/decision")
    connection.putheader("Content-Type", "application/json")
    connection.putheader("Content-Length", str(500 * 2**20))
    connection.endheaders()
    connection.send(b"{" + b" " * 65536)
    answer = connection.getresponse()
    assert answer.status == 413 and "at most" in json.loads(answer.read())["error"]
    connection.close()
    # not announced (chunked): read up to the limit, then refused
    chunks = (b" " * 65536 for _ in range(MAX_BODY_BYTES // 65536 + 2))
    connection = http.client.HTTPConnection(host, int(port), timeout=10)
    connection.request(
        "POST", "/api/decision", body=chunks, headers={"Content-Type": "application/json"}, encode_chunked=True
    )
    assert connection.getresponse().status == 413
    connection.close()
    assert not (home.annotations / "inbox").exists()


def test_an_unknown_recording_is_named_without_the_home_path(page):
    url, proposal, home = page
    status, answer = _call(url, "/api/recording/nobody-01")
    assert status == 404 and "no proposal for recording nobody-01" in answer["error"], answer
    body = decision(proposal, recording_id="nobody-01").model_dump_json()
    status, answer = _call(url, "/api/decision", body, {"Content-Type": "application/json"})
    assert status == 404 and str(home.root) not in answer["error"] and "nobody-01" in answer["error"], answer


def test_a_broken_model_pointer_leaves_the_page_working(page):
    url, _, home = page
    pointer = home.models / "skill_classifier" / "current.json"
    pointer.parent.mkdir(parents=True)
    for broken in (b"{not json", b"[]", b'{"no": "version"}', b"\xff"):
        pointer.write_bytes(broken)
        for path in ("/", "/recording/demo-task-01", "/library"):
            assert _call(url, path)[0] == 200, (broken, path)
        status, answer = _call(url, "/api/status/demo-task-01")
        assert status == 200 and answer["model_now"] == "" and answer["status"] == "waiting", (broken, answer)


@pytest.mark.parametrize("name", ["Wipe Table", "<b>x</b>"])
def test_a_skill_name_outside_the_rule_is_refused_over_http(page, name):
    url, proposal, home = page
    text = json.loads(decision(proposal).model_dump_json())
    for choice in ("new", "relabel"):
        text["segments"] = [{"decision": "accept"}, {"decision": choice, "skill": name}]
        status, answer = _call(url, "/api/decision", json.dumps(text), {"Content-Type": "application/json"})
        assert status == 400 and f"{name!r} is not a skill name" in answer["error"], answer
    assert not (home.annotations / "inbox").exists()


def test_a_saved_decision_is_named_by_its_place_in_the_home_not_the_home_path(page):
    url, proposal, home = page
    status, answer = _call(
        url, "/api/decision", decision(proposal).model_dump_json(), {"Content-Type": "application/json"}
    )
    assert status == 200 and str(home.root) not in json.dumps(answer), answer
    assert (home.root / answer["written"]).is_file() and answer["written"].startswith("annotations/inbox/")

"""Security review, as tests: pages bind to localhost, a web site cannot post decisions or
read the review page through DNS rebinding, no stored path escapes the home, models load
without running code (tests/test_rocket.py), and a decision names its reviewer."""

import json
import urllib.error
import urllib.request

import pandas as pd
import pytest

from conftest import serving
from pipelines.cli import build_parser
from pipelines.review_app import LOOPBACK_NAMES, create_app
from skillbank.annotations import DecisionError, parse_decision
from skillbank.recordings.registry import Registry
from test_annotations import decision, write_proposal


def test_every_server_binds_to_localhost_unless_told_otherwise():
    parser = build_parser()
    assert parser.parse_args(["ui"]).host == "127.0.0.1"
    assert parser.parse_args(["review", "serve"]).host == "127.0.0.1"


def _call(url, path, body=None, headers=None):
    """(status, parsed JSON or text) of a request to the page, errors included."""
    data = body.encode() if isinstance(body, str) else body
    request = urllib.request.Request(url + path, data=data, headers=headers or {}, method="POST" if data is not None else "GET")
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
    home.lake.mkdir(parents=True)
    pd.DataFrame({"skill": ["line_px", "circle_cw"], "source": ["simulated:p/expert"] * 2}).to_parquet(home.lake / "skill_library.parquet")
    proposal = write_proposal(home.lake)
    with serving(create_app(home, LOOPBACK_NAMES)) as url:
        yield url, proposal, home


def test_a_decision_cannot_be_posted_from_another_site(page):
    url, proposal, home = page
    body = decision(proposal).model_dump_json()
    host = url.split("://")[1]
    # what a form or a no-cors fetch of another site can send without asking first: refused
    status, answer = _call(url, "/api/decision", body, {"Content-Type": "text/plain"})
    assert status == 403 and "application/json" in answer["error"]
    status, answer = _call(url, "/api/decision", body, {"Content-Type": "application/json", "Origin": "http://evil.example"})
    assert status == 403 and "another site" in answer["error"]
    assert not (home.annotations / "inbox").exists()  # nothing written
    status, answer = _call(url, "/api/decision", body, {"Content-Type": "application/json", "Origin": f"http://{host}"})
    assert status == 200, answer
    assert len(list((home.annotations / "inbox").iterdir())) == 1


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
    (home.root / "registry.json").write_text(json.dumps({
        "../secret.mcap": {"key": "secret", "sha256": "0", "size": 9, "mtime_ns": 0},
        str(outside): {"key": "absolute", "sha256": "0", "size": 9, "mtime_ns": 0},
        "inbox/../../secret.mcap": {"key": "dotted", "sha256": "0", "size": 9, "mtime_ns": 0},
        "raw/x/ok.mcap": {"key": "../escape", "sha256": "0", "size": 9, "mtime_ns": 0},
        "raw/x/fine.mcap": {"key": "fine", "sha256": "0", "size": 9, "mtime_ns": 0},
    }))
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


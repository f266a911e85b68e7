"""The review page in a real browser (Debian's headless chromium through Selenium): open the
queue, open a recording, drag a cut, relabel a segment, name a new skill, see a refusal
keep what was entered, save, and the annotation sensor turns the file into an asset; the
queue's order, filters and "confirm every unflagged single skill", the reviewer's name
asked for and remembered, and the links to and from the Dagster UI."""

import numpy as np
import pandas as pd
import pytest
from conftest import CHROMIUM, DRIVER, NO_BROWSER, serving
from test_annotations import REC, write_proposal
from test_review_queue import queue_home

pytestmark = pytest.mark.skipif(not (CHROMIUM and DRIVER), reason=NO_BROWSER)


def make_home(root):
    """A small lake: one task recording with a proposal, its preprocessed table, a library."""
    from skillbank.home import Home

    home = Home(root)
    home.lake.mkdir(parents=True)
    write_proposal(home.lake)
    t = np.round(np.arange(0, 1000) / 100.0 + 100.0, 6)
    xyz = np.column_stack([0.5 + 0.1 * np.sin(t), 0.1 * np.cos(t), 0.25 + 0.02 * np.sin(3 * t)])
    (home.lake / "preprocessed").mkdir()
    pd.DataFrame({"recording_id": REC, "t": t, "x": xyz[:, 0], "y": xyz[:, 1], "z": xyz[:, 2]}).to_parquet(
        home.lake / "preprocessed" / f"{REC}.parquet"
    )
    u = np.linspace(0, 2 * np.pi, 200)
    shapes = {
        "line_px": (u / 20, 0 * u, 0 * u),
        "circle_cw": (0.1 * np.cos(u), -0.1 * np.sin(u), 0 * u),
        "updown_z": (0 * u, u / 30, 0.05 * np.abs(np.sin(2 * u))),
    }
    pd.DataFrame(
        [
            {
                "template_id": f"expert-{s}-01",
                "skill": s,
                "source": "simulated:p/expert",
                "duration_s": 5.0,
                "x": x,
                "y": y,
                "z": z,
            }
            for s, (x, y, z) in shapes.items()
        ]
    ).to_parquet(home.lake / "skill_library.parquet")
    pd.DataFrame(
        {
            "recording_id": [REC],
            "role": ["demo"],
            "kind": ["task"],
            "label": ["t"],
            "start_time": ["2026-01-05T09:00:00Z"],
        }
    ).to_parquet(home.lake / "raw_recordings.parquet")
    return home


@pytest.fixture
def home(tmp_path):
    return make_home(tmp_path / "home")


@pytest.fixture
def server(home):
    from pipelines.app.review_app import create_app

    with serving(create_app(home)) as url:
        yield url


def test_an_operator_decides_with_the_mouse(home, server, browser, tmp_path):
    # long: one operator's session in the browser, click after click
    import dagster as dg
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    from assets.annotations import annotation_decisions
    from assets.resources import SkillbankHome
    from pipelines.io_managers import LakeIOManager
    from pipelines.sensors import annotations_sensor
    from skillbank.review.decisions import parse_decision
    from skillbank.review.store import AnnotationFolders

    wait = WebDriverWait(browser, 20)
    browser.get(server + "/")
    assert "Waiting for review (1)" in browser.find_element(By.ID, "title").text
    browser.save_screenshot(str(tmp_path / "queue.png"))
    browser.find_element(By.LINK_TEXT, REC).click()

    wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "#segments tbody tr")) == 2)
    rows = browser.find_elements(By.CSS_SELECTOR, "#segments tbody tr")
    assert "line_px" in rows[0].text and "looks new" in rows[1].text  # the proposal, its novelty flag
    before = rows[0].find_element(By.CLASS_NAME, "to").text
    ActionChains(browser).click_and_hold(browser.find_element(By.CSS_SELECTOR, "#cut-0 rect")).move_by_offset(
        120, 0
    ).release().perform()
    after = browser.find_elements(By.CSS_SELECTOR, "#segments tbody tr")[0].find_element(By.CLASS_NAME, "to").text
    assert float(after.split()[0]) > float(before.split()[0]) + 1.0, (before, after)  # the cut moved later

    Select(rows[0].find_element(By.CLASS_NAME, "choice")).select_by_value("skill:updown_z")
    Select(rows[1].find_element(By.CLASS_NAME, "choice")).select_by_value("new")
    name = rows[1].find_element(By.CLASS_NAME, "new-name")
    name.send_keys("Stir It!")  # not a valid name: refused, with the reason, and nothing is lost
    browser.find_element(By.ID, "reviewer").clear()
    browser.find_element(By.ID, "reviewer").send_keys("anna")
    browser.find_element(By.ID, "save").click()
    message = wait.until(lambda d: d.find_element(By.CSS_SELECTOR, "#message.error"))
    assert "lower-case letters" in message.text and name.get_attribute("value") == "Stir It!"
    assert not list((home.annotations / "inbox").glob("*.json")) if (home.annotations / "inbox").exists() else True
    browser.save_screenshot(str(tmp_path / "refused.png"))

    name.clear()
    name.send_keys("stir")
    browser.find_element(By.ID, "save").click()
    wait.until(lambda d: d.find_element(By.CSS_SELECTOR, "#message.ok"))
    (written,) = (home.annotations / "inbox").glob("*.json")
    decision = parse_decision(written.read_bytes())
    assert decision.reviewer == "anna" and decision.change_points_s[0] == pytest.approx(
        float(after.split()[0]), abs=0.01
    )
    assert [(s.decision, s.skill) for s in decision.segments] == [("relabel", "updown_z"), ("new", "stir")]
    wait.until(lambda d: "waits in the inbox" in d.find_element(By.ID, "progress").text)
    browser.save_screenshot(str(tmp_path / "recording.png"))

    # the annotation sensor takes it in and its run makes the annotation asset
    with dg.instance_for_test() as instance:
        instance.add_dynamic_partitions("recordings", [REC])
        resources = {"home": SkillbankHome(root=str(home.root)), "io_manager": LakeIOManager(base_path=str(home.lake))}
        tick = annotations_sensor(dg.build_sensor_context(instance=instance, resources={"home": resources["home"]}))
        (request,) = tick.run_requests
        result = dg.materialize(
            [annotation_decisions], partition_key=request.partition_key, instance=instance, resources=resources
        )
        assert result.success
    table = pd.read_parquet(home.lake / "annotation_decisions" / f"{REC}.parquet")
    assert list(table["skill"]) == ["updown_z", "stir"] and list(table["template"]) == [False, True]
    assert AnnotationFolders(home.annotations).latest(REC)[0].reviewer == "anna"
    wait.until(lambda d: "Taken in by the annotation sensor" in d.find_element(By.ID, "progress").text)

    browser.get(server + "/library")
    assert len(browser.find_elements(By.CSS_SELECTOR, "#library tbody tr")) == 3
    assert all(
        img.get_attribute("naturalWidth") != "0" for img in browser.find_elements(By.CSS_SELECTOR, "#library img")
    )
    browser.save_screenshot(str(tmp_path / "library.png"))
    print("screenshots in", tmp_path)


def test_a_bad_recording_id_is_refused_not_a_path(home, server):
    import json
    import urllib.error
    import urllib.request

    for bad, code in (("a%7Cb", 400), ("nobody-01", 404)):  # "a|b" is no recording id; nobody-01 has no proposal
        with pytest.raises(urllib.error.HTTPError) as caught:
            urllib.request.urlopen(f"{server}/api/recording/{bad}", timeout=10)
        assert caught.value.code == code and "error" in json.loads(caught.value.read())
    with pytest.raises(urllib.error.HTTPError) as caught:  # a path through the id goes nowhere
        urllib.request.urlopen(f"{server}/api/recording/..%2F..%2Fraw_recordings", timeout=10)
    assert caught.value.code == 404


@pytest.fixture
def queue_server(tmp_path, monkeypatch):
    from pipelines.app.review_app import create_app

    monkeypatch.setenv("SKILLBANK_DAGSTER_URL", "http://dagster.example:3000")
    home = queue_home(tmp_path / "queue_home")
    with serving(create_app(home)) as url:
        yield url, home


def _listed(browser):
    from selenium.webdriver.common.by import By

    return [r.get_attribute("data-recording") for r in browser.find_elements(By.CSS_SELECTOR, "#queue tbody tr")]


def test_the_queue_filters_and_confirms_every_unflagged_single_skill(queue_server, browser, monkeypatch):
    # long: the queue page as an operator uses it: order, filters, the name asked for, the batch, the links
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    from skillbank.review.decisions import parse_decision
    from skillbank.review.links import review_page_url

    url, home = queue_server
    wait = WebDriverWait(browser, 20)
    browser.get(url + "/")
    order = ["single-new-01", "task-close-01", "single-middle-01", "old-sure-01", "late-sure-01", "single-cut-01"]
    assert _listed(browser) == order  # flagged new, then the least sure; ties oldest first
    assert "margin 0.04 between line_px and line_py" in browser.find_element(By.ID, "queue").text
    browser.find_element(By.ID, "only-flagged").click()
    browser.find_element(By.ID, "filter").click()
    wait.until(lambda d: "flagged=1" in d.current_url)
    assert _listed(browser) == ["single-new-01"] and browser.find_element(By.ID, "only-flagged").is_selected()
    assert "looks new: score 1.84, threshold 1.20" in browser.find_element(By.ID, "queue").text
    browser.find_element(By.ID, "only-flagged").click()
    browser.find_element(By.ID, "only-uncertain").click()
    Select(browser.find_element(By.ID, "only-kind")).select_by_value("skill")
    browser.find_element(By.ID, "filter").click()
    wait.until(lambda d: "kind=skill" in d.current_url)
    assert _listed(browser) == ["single-middle-01"]

    browser.get(url + "/")
    assert "Who is reviewing?" in browser.find_element(By.ID, "reviewer-note").text  # none stored: asked for
    (home.lake / "segment_predictions" / "late-sure-01.parquet").write_bytes(b"damaged")  # since the page was shown
    browser.find_element(By.ID, "confirm-unflagged").click()
    message = wait.until(lambda d: d.find_element(By.CSS_SELECTOR, "#message.error"))
    assert "enter your name" in message.text and not (home.annotations / "inbox").exists()
    browser.find_element(By.ID, "reviewer").send_keys("anna")
    browser.find_element(By.ID, "confirm-unflagged").click()
    wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "#batch-result .batch-line"))
    lines = [p.text for p in browser.find_elements(By.CSS_SELECTOR, "#batch-result .batch-line")]
    assert lines[0] == "Confirmed 2 single-skill recording(s) as anna."
    assert lines[1].startswith("Refused late-sure-01: its tables cannot be read") and len(lines) == 2
    written = [parse_decision(p.read_bytes()) for p in (home.annotations / "inbox").glob("*.json")]
    assert sorted(d.recording_id for d in written) == ["old-sure-01", "single-middle-01"]
    assert {d.reviewer for d in written} == {"anna"}
    statuses = {
        r.get_attribute("data-recording"): r.find_element(By.CLASS_NAME, "status").text
        for r in browser.find_elements(By.CSS_SELECTOR, "#queue tbody tr")
    }
    assert statuses["old-sure-01"] == "pending" and statuses["single-new-01"] == "waiting"
    browser.refresh()
    assert browser.find_element(By.ID, "reviewer").get_attribute("value") == "anna"  # remembered in this browser

    # the partition's link (as its materialisation metadata has it) opens the recording's page, which links back
    monkeypatch.setenv("SKILLBANK_REVIEW_URL", url)
    browser.get(review_page_url("single-new-01"))
    assert browser.find_element(By.ID, "title").text == "single-new-01"
    link = browser.find_element(By.ID, "dagster-link").get_attribute("href")
    assert link == "http://dagster.example:3000/assets/segment_proposals?view=partitions&partition=single-new-01"


def test_the_recording_page_asks_for_a_name_and_keeps_what_was_entered(home, server, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    wait = WebDriverWait(browser, 20)
    browser.get(server + f"/recording/{REC}")
    wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "#segments tbody tr")) == 2)
    assert browser.find_element(By.ID, "reviewer").get_attribute("value") == ""  # never the login name
    choice = Select(browser.find_elements(By.CSS_SELECTOR, "#segments .choice")[0])
    choice.select_by_value("skill:updown_z")
    browser.find_element(By.ID, "save").click()
    message = wait.until(lambda d: d.find_element(By.CSS_SELECTOR, "#message.error"))
    assert "enter your name" in message.text and not (home.annotations / "inbox").exists()
    assert choice.first_selected_option.get_attribute("value") == "skill:updown_z"
    row = browser.find_elements(By.CSS_SELECTOR, "#segments tbody tr")[1]
    assert "looks new: score 1.50, threshold not stored" in row.text and "1.00" not in row.text  # words, not scores


def test_the_queue_says_when_the_gate_kept_the_models_and_why(queue_server, browser):
    from selenium.webdriver.common.by import By

    from skillbank.review.promotions import promote_anyway, write_verdict

    url, home = queue_server
    browser.get(url + "/")
    assert not browser.find_elements(By.ID, "gate")  # nothing refused: nothing said
    reason = "this template would drop known-skill accuracy from 100 % to 76 % on 68 items <b>(15 now read as x)</b>"
    write_verdict(home.models, {"candidate": "cand01", "current": "cur01", "passed": False, "reason": reason})
    browser.get(url + "/")
    said = browser.find_element(By.ID, "gate").text
    assert "re-trained model cand01 NOT made current (still cur01)" in said
    assert "<b>(15 now read as x)</b>" in said  # shown as text, never as markup
    assert "skillbank review promote cand01 --reviewer NAME" in said
    promote_anyway(home.models, home.annotations, "cand01", "anna", "needed")
    browser.get(url + "/")
    assert not browser.find_elements(By.ID, "gate")  # promoted by a person: no refusal waits


def test_an_added_cut_makes_segments_the_model_reads(small_session, ran_home, browser, tmp_path):
    # a real model: the segments of an added cut are as the model reads them, not named after the proposal's
    import shutil

    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    from pipelines.app.review_app import create_app
    from skillbank.home import Home
    from skillbank.review.decisions import parse_decision
    from skillbank.review.queue import Review

    _, specs, _ = small_session
    home = Home(tmp_path / "home")
    shutil.copytree(ran_home.root, home.root, symlinks=True)
    task = next(s.recording_id for s in specs if s.kind == "task")
    proposed = Review(home).show(task)
    wait = WebDriverWait(browser, 30)
    with serving(create_app(home)) as url:
        browser.get(url + f"/recording/{task}")
        rows = "#segments tbody tr"
        wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, rows)) == len(proposed["segments"]))
        assert {r.get_attribute("data-read-by") for r in browser.find_elements(By.CSS_SELECTOR, rows)} == {"proposal"}
        browser.find_element(By.ID, "add-cut").click()
        read = wait.until(
            lambda d: (lambda r: r if {e.get_attribute("data-read-by") for e in r} == {"model"} else None)(
                d.find_elements(By.CSS_SELECTOR, rows)
            )
        )
        cuts = [float(r.find_element(By.CLASS_NAME, "from").text.split()[0]) for r in read[1:]]
        expected = Review(home).read(task, cuts)
        assert len(read) == len(proposed["segments"]) + 1
        assert [r.find_elements(By.TAG_NAME, "td")[3].text for r in read] == [e["skill"] for e in expected]
        browser.find_element(By.ID, "reviewer").send_keys("anna")
        browser.find_element(By.ID, "save").click()
        wait.until(lambda d: d.find_element(By.CSS_SELECTOR, "#message.ok"))
    (written,) = (home.annotations / "inbox").glob("*.json")
    decision = parse_decision(written.read_bytes())
    assert [(s.decision, s.skill) for s in decision.segments] == [("relabel", e["skill"]) for e in expected]

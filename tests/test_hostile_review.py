"""Hostile labels on the review page: skill names and template ids that are HTML or script,
written straight into the lake (a table made before names were checked, or by a tool that
bypasses the checks). Every page that shows them must show them as text, run nothing, and
post nothing; and ``skillbank import`` must not let such a label in."""

import json
import time
import urllib.request

import numpy as np
import pandas as pd
import pytest
from conftest import serving
from test_annotations import REC
from test_review_page import make_home

# each one, if it ran, would mark the page and post a decision under someone else's name
POST = (
    "fetch('/api/recording/" + REC + "').then(r=>r.json()).then(d=>fetch('/api/decision',{method:'POST',"
    "headers:{'Content-Type':'application/json'},body:JSON.stringify({recording_id:d.recording_id,"
    "proposal_id:d.proposal_id,reviewer:'mallory',change_points_s:d.change_points_s,"
    "segments:d.segments.map(()=>({decision:'accept'}))})}))"
)
IMG = f"<img src=x onerror=\"window.pwned='img';document.title='pwned';{POST}\">"
SCRIPT = "<script>window.pwned='script';document.title='pwned'</script>"
SVG = "\"><svg onload=\"window.pwned='svg';document.title='pwned'\">"
PAYLOADS = (IMG, SCRIPT, SVG)


def hostile_home(root):
    """make_home's lake, with the payloads as library skills, proposed skills and runners-up,
    and a template id with a ``#`` (as reviewed templates have)."""
    home = make_home(root)
    u = np.linspace(0, 2 * np.pi, 200)
    shapes = [(0.1 * np.cos(u), 0.1 * np.sin(u), 0 * u), (u / 20, 0 * u, 0 * u), (0 * u, u / 30, 0.05 * np.sin(u))]
    rows = [
        {
            "template_id": f"expert-{i}-01",
            "skill": skill,
            "source": "simulated:p/expert",
            "duration_s": 5.0,
            "x": x,
            "y": y,
            "z": z,
        }
        for i, (skill, (x, y, z)) in enumerate(zip(PAYLOADS, shapes))
    ]
    rows.append(
        {
            "template_id": f"{REC}#1",
            "skill": "line_px",
            "source": "review:anna",
            "duration_s": 5.0,
            "x": u / 20,
            "y": 0 * u,
            "z": 0 * u,
        }
    )
    pd.DataFrame(rows).to_parquet(home.lake / "skill_library.parquet")
    path = home.lake / "segment_predictions" / f"{REC}.parquet"
    predictions = pd.read_parquet(path)
    predictions["skill"] = [IMG, SCRIPT]
    predictions["ranked_skills"] = [[IMG, SVG, SCRIPT], [SCRIPT, IMG, SVG]]
    predictions.to_parquet(path)
    return home


@pytest.fixture
def hostile(tmp_path):
    from pipelines.app.review_app import create_app

    home = hostile_home(tmp_path / "home")
    with serving(create_app(home)) as url:
        yield url, home


def test_hostile_labels_show_as_text_and_run_nothing(hostile, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    url, home = hostile
    wait = WebDriverWait(browser, 20)
    for path in ("/", f"/recording/{REC}", "/library"):
        with urllib.request.urlopen(url + path, timeout=10) as answer:
            assert "script-src 'self'" in answer.headers["Content-Security-Policy"], path
            assert answer.headers["X-Content-Type-Options"] == "nosniff"

    browser.get(url + "/")
    queue = browser.find_element(By.ID, "queue").text
    assert IMG in queue and SCRIPT in queue

    browser.get(url + f"/recording/{REC}")
    wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "#segments tbody tr")) == 2)
    wait.until(lambda d: len(d.find_elements(By.CSS_SELECTOR, "#templates figure")) == 4)
    rows = [r.text for r in browser.find_elements(By.CSS_SELECTOR, "#segments tbody tr")]
    assert IMG in rows[0] and SVG in rows[0] and SCRIPT in rows[1]  # the skill and its runners-up, as text
    captions = [c.text for c in browser.find_elements(By.CSS_SELECTOR, "#templates figcaption")]
    assert set(PAYLOADS) <= set(captions)
    options = [o.text for o in browser.find_elements(By.CSS_SELECTOR, "#segment-0 option")]
    assert all(p in options for p in PAYLOADS)
    wait.until(
        lambda d: all(i.get_attribute("complete") == "true" for i in d.find_elements(By.CSS_SELECTOR, "#templates img"))
    )
    assert all(
        img.get_attribute("naturalWidth") != "0" for img in browser.find_elements(By.CSS_SELECTOR, "#templates img")
    )
    checked = browser.title, browser.execute_script("return window.pwned === undefined")

    browser.get(url + "/library")
    library = browser.find_element(By.ID, "library").text
    assert all(p in library for p in PAYLOADS)
    images = browser.find_elements(By.CSS_SELECTOR, "#library img")
    assert len(images) == 4 and all(img.get_attribute("naturalWidth") != "0" for img in images)  # the one with "#" too
    time.sleep(1.0)  # what a payload's fetch would post has had time to arrive

    assert checked == (f"skillbank review: {REC}", True)
    assert browser.execute_script("return window.pwned === undefined") and "pwned" not in browser.title
    assert not (home.annotations / "inbox").exists() or not list((home.annotations / "inbox").iterdir())


def test_a_template_image_whose_id_has_a_hash_is_served(hostile):
    url, _ = hostile
    with urllib.request.urlopen(f"{url}/template/{REC}%231.png", timeout=30) as answer:
        assert answer.status == 200 and answer.headers["Content-Type"] == "image/png"
        assert answer.read(8) == b"\x89PNG\r\n\x1a\n"
    with urllib.request.urlopen(url + "/library", timeout=30) as answer:
        assert f'src="/template/{REC}%231.png"' in answer.read().decode()


def test_skillbank_import_refuses_a_hostile_skill_label(home, tmp_path, capsys):
    from pipelines.app.cli import main

    t = np.arange(200) / 50.0
    table = pd.concat(
        [
            pd.DataFrame({"demo_id": f"d{i}", "skill": label, "t": t, "x": 0.1 * np.cos(t), "y": 0.1 * np.sin(t)})
            for i, label in enumerate(PAYLOADS)
        ]
    )
    source = tmp_path / "hostile.parquet"
    table.to_parquet(source)
    assert main(["import", str(source), "--json"]) == 1  # nothing imported, all refused
    answer = json.loads(capsys.readouterr().out)
    assert answer["imported"] == [] and len(answer["rejected"]) == 3
    assert all("not a skill name" in r["reason"] for r in answer["rejected"])
    assert not list(home.raw.glob("imported/*"))

"""The docs document what the code defines (profile parameters, catalogue columns, skills,
the proposal, decision and program tables, the damaged-input corpus), and every measured
figure in them is generated: each block is what `skillbank figures --docs` renders from the
committed snapshot (docs/results/), or a benchmark's saved output."""

import re
from dataclasses import fields

import pytest

from skillbank.evaluation.headline import (
    BENCHMARK_BLOCK,
    FIGURES_BLOCK,
    RUN_FILE,
    SNAPSHOT_TABLES,
    benchmark_blocks,
    doc_blocks,
    render_blocks,
    rewrite_blocks,
)
from skillbank.home import REPO_ROOT
from skillbank.recordings.catalog import CATALOGUE_COLUMNS
from skillbank.sim.demonstrator import PROFILES
from skillbank.sim.skills import SKILLS

DOCS = REPO_ROOT / "docs"
SNAPSHOT = DOCS / "results"
README = (REPO_ROOT / "README.md").read_text()
PAGES = {path.name: path.read_text() for path in sorted(DOCS.glob("*.md"))}
ALL = {"README.md": README, **PAGES}


def test_every_profile_parameter_is_documented():
    for f in fields(PROFILES["expert"]):
        if f.name != "name":
            assert f"`{f.name}`" in PAGES["simulation.md"], f.name


def test_every_catalogue_column_and_skill_is_documented():
    for column in CATALOGUE_COLUMNS:
        assert f"`{column}`" in PAGES["lake.md"], column
    for skill in SKILLS:
        assert f"`{skill}`" in PAGES["simulation.md"], skill


def test_readme_gives_the_commands_on_its_first_screen_and_stays_short():
    first_screen = "\n".join(README.splitlines()[:25])
    for command in ("make run", "make test", "make ui"):
        assert command in first_screen
    assert len(README.splitlines()) <= 250


def test_every_column_of_the_proposal_decision_and_program_tables_is_documented():
    from skillbank.review.programs import PROGRAM_COLUMNS
    from skillbank.review.tables import DECISION_COLUMNS
    from skillbank.segmentation.proposals import PREDICTION_COLUMNS, PROPOSAL_COLUMNS

    for page, tables in (
        ("segmentation.md", (PROPOSAL_COLUMNS, PREDICTION_COLUMNS)),
        ("review.md", (DECISION_COLUMNS, PROGRAM_COLUMNS)),
    ):
        for columns in tables:
            for column in columns:
                assert f"`{column}`" in PAGES[page] or column.startswith(("start_", "end_")), (page, column)


def test_every_case_of_the_damaged_input_corpus_is_listed_with_its_outcome():
    from damaged_corpus import CASES, LONG

    from skillbank.names import as_text

    for case in CASES:
        if case.name != LONG:
            shown = f"`{as_text(case.name)}`".replace("|", "\\|")
            (row,) = [
                line
                for line in PAGES["lake.md"].splitlines()
                if line.startswith("| ") and shown in line.split(" | ")[0]
            ]
            assert f"| {case.outcome} |" in row, case.name


def test_the_snapshot_holds_what_the_docs_quote():
    import json

    for name in [*SNAPSHOT_TABLES, "runs.csv", "steps.csv"]:
        assert (SNAPSHOT / name).stat().st_size > 0, name
    run = json.loads((SNAPSHOT / RUN_FILE).read_text())
    assert re.fullmatch(r"[0-9a-f]{40}", run["commit"]) and {"thesis", "heldout"} <= set(run["plans"])


@pytest.mark.parametrize("page", sorted(ALL))
def test_every_figure_block_is_what_skillbank_figures_renders_from_the_snapshot(page):
    """A figure typed into a block, or a snapshot saved without `skillbank figures --docs`,
    fails here: regenerate with `skillbank figures --save --docs` (docs/results.md)."""
    text, rendered = ALL[page], render_blocks(SNAPSHOT)
    for name, body in doc_blocks(text, FIGURES_BLOCK):
        assert name in rendered, f"{page}: no renderer for block {name!r}"
        assert body == rendered[name], f"{page}: block {name!r} differs from `skillbank figures --docs`"
        assert "|" not in body or len(body.splitlines()) > 3, f"{page}: block {name!r} has no data row"
    for name, body in doc_blocks(text, BENCHMARK_BLOCK):
        saved = benchmark_blocks(SNAPSHOT)
        assert name in saved, f"{page}: no docs/results/bench_{name}.txt for block {name!r}"
        assert body == saved[name], f"{page}: block {name!r} differs from docs/results/bench_{name}.txt"
    assert rewrite_blocks(text, FIGURES_BLOCK, rendered)[0] == text


def test_the_figures_the_docs_are_read_for_are_there():
    """The results page quotes the headline, every segmentation method, the ROCKET variants
    and the step times; the README says how long make run took; the recognition page shows
    the foreign libraries."""
    names = {page: {name for name, _ in doc_blocks(text, FIGURES_BLOCK)} for page, text in ALL.items()}
    assert {"headline", "segmentation methods", "rocket variants", "step times", "make run time"} <= names["results.md"]
    assert "make run time" in names["README.md"] and "foreign library" in names["recognition.md"]


def _anchor(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_every_page_is_linked_from_the_readme_and_every_link_resolves():
    for name in PAGES:
        assert f"(docs/{name}" in README, name
    for page, text in ALL.items():
        folder = REPO_ROOT if page == "README.md" else DOCS
        for target, anchor in re.findall(r"\]\(([^)#\s]*)(?:#([^)\s]+))?\)", text):
            if target.startswith(("http://", "https://")):
                continue
            path = (folder / target).resolve() if target else folder / page
            assert path.exists(), f"{page}: link to {target}"
            if anchor:
                headings = re.findall(r"^#+ (.+)$", path.read_text(), flags=re.M)
                assert anchor in {_anchor(h) for h in headings}, f"{page}: link to {target}#{anchor}"


def test_every_run_config_is_documented_as_the_code_defines_it():
    """The docs' parameter tables are generated from the assets' run configs (which are made
    from the domain dataclasses): a default or a meaning typed into the docs fails here;
    regenerate with `skillbank figures --docs`."""
    from assets.params import PARAMETERS_BLOCK, parameter_blocks

    expected, seen = parameter_blocks(), set()
    for page, text in ALL.items():
        for name, body in doc_blocks(text, PARAMETERS_BLOCK):
            assert name in expected, f"{page}: no asset with a run config named {name!r}"
            assert body == expected[name], f"{page}: the {name!r} settings differ from the code's"
            seen.add(name)
    assert seen == set(expected), f"run configs the docs do not show: {sorted(set(expected) - seen)}"


def test_every_lake_table_is_documented_as_its_asset_declares_it():
    """The docs' column tables are generated from the columns each asset declares (the same
    the Parquet files and the UI carry): a column typed into the docs by hand fails here;
    regenerate with `skillbank figures --docs`."""
    from assets.schema import COLUMNS_BLOCK, column_blocks

    expected, seen = column_blocks(), set()
    for page, text in ALL.items():
        for name, body in doc_blocks(text, COLUMNS_BLOCK):
            assert name in expected, f"{page}: no lake table named {name!r}"
            assert body == expected[name], f"{page}: the columns of {name!r} differ from the code's"
            seen.add(name)
    catalogue_columns = {"raw_recording", "evaluation_recordings"}  # shown as raw_recordings' columns
    assert seen == set(expected) - catalogue_columns, f"tables the docs do not show: {sorted(set(expected) - seen)}"

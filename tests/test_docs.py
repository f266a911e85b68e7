"""The README documents what the code defines: profile parameters and catalogue columns."""

from dataclasses import fields

from skillbank.home import REPO_ROOT
from skillbank.recordings.catalog import CATALOGUE_COLUMNS
from skillbank.sim.demonstrator import PROFILES
from skillbank.sim.skills import SKILLS

README = (REPO_ROOT / "README.md").read_text()


def test_every_profile_parameter_is_documented():
    for f in fields(PROFILES["expert"]):
        if f.name != "name":
            assert f"`{f.name}`" in README, f.name


def test_every_catalogue_column_and_skill_is_documented():
    for column in CATALOGUE_COLUMNS:
        assert f"`{column}`" in README, column
    for skill in SKILLS:
        assert f"`{skill}`" in README, skill


def test_readme_gives_the_commands_on_its_first_screen():
    first_screen = "\n".join(README.splitlines()[:25])
    for command in ("make run", "make test", "make ui"):
        assert command in first_screen


def test_every_column_of_the_proposal_decision_and_program_tables_is_documented():
    from skillbank.review.programs import PROGRAM_COLUMNS
    from skillbank.review.tables import DECISION_COLUMNS
    from skillbank.segmentation.proposals import PREDICTION_COLUMNS, PROPOSAL_COLUMNS

    for columns in (PROPOSAL_COLUMNS, PREDICTION_COLUMNS, DECISION_COLUMNS, PROGRAM_COLUMNS):
        for column in columns:
            assert f"`{column}`" in README or column.startswith(("start_", "end_")), column


def test_every_case_of_the_damaged_input_corpus_is_listed_with_its_outcome():
    from damaged_corpus import CASES, LONG

    from skillbank.names import as_text

    for case in CASES:
        if case.name != LONG:
            shown = f"`{as_text(case.name)}`".replace("|", "\\|")
            (row,) = [line for line in README.splitlines() if line.startswith("| ") and shown in line.split(" | ")[0]]
            assert f"| {case.outcome} |" in row, case.name


def test_the_readme_quotes_measured_figures_as_skillbank_figures_prints_them():
    """The figure tables of the README are pasted output of `skillbank figures` (from a run's
    reports), never typed: each block has the renderer's own header."""
    import pandas as pd

    from skillbank.evaluation.headline import foreign_markdown, headline_markdown, segmentation_methods_markdown

    readme = README
    empty = pd.DataFrame()
    headers = {"headline": headline_markdown(pd.DataFrame(columns=["report", "figure"])).splitlines()[0],
               "segmentation methods": segmentation_methods_markdown(empty, empty).splitlines()[0],
               "foreign library": foreign_markdown(empty).splitlines()[0]}
    for name, header in headers.items():
        block = readme.split(f"<!-- skillbank figures: {name} -->\n", 1)[1].split("<!-- end -->", 1)[0]
        assert block.splitlines()[0] == header, name
        assert "figures" not in block.splitlines()[2].lower()  # a data row, not a placeholder

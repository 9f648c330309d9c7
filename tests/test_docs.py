"""The reference pages are what the code generates: the study keys from the schema, each scene's
parameters, responses and levels from its declaration (`python -m dem_cal.docgen` rewrites them)."""
from conftest import ROOT
from dem_cal.docgen import BEGIN, END, scene_reference, study_reference, with_scene_reference
from dem_cal.scenes import available_scenes, load_scene


def test_the_study_reference_lists_every_schema_key_as_generated():
    page = (ROOT / "docs" / "study_reference.md").read_text()
    assert page == study_reference(), "docs/study_reference.md is stale: run python -m dem_cal.docgen"
    for key in ("`calibration.second_objective.response`", "`targets[].tolerance_kind`", "`design_seeds`"):
        assert key in page


def test_every_scene_page_holds_its_generated_declaration():
    for name in available_scenes():
        decl = load_scene(name)
        page = (ROOT / "docs" / "scenes" / f"{name}.md").read_text()
        assert page.count(BEGIN) == 1 and page.count(END) == 1, name
        assert scene_reference(decl) in page, f"docs/scenes/{name}.md is stale: run python -m dem_cal.docgen"
        assert with_scene_reference(page, decl) == page  # rewriting changes nothing
        assert all(f"| `{p}` |" in page for p in decl.parameters) and all(f"| `{r}` |" in page for r in decl.responses)

"""The documentation's promises about itself, checked without building the site.

The build (``mkdocs build --strict``) runs every example; these tests keep the structure
honest: every registered law has a page with every section the issue asks for, every code
block is of a kind the build knows how to check, every page is in the navigation, and every
public module reaches the API reference.
"""

from __future__ import annotations

import re

import pytest
import tomllib

import roboctl
from roboctl.experiments.registry import CONTROLLERS
from roboctl.experiments.scenario import Scenario

from .helpers import DOCS, ROOT, docs_hook, pages

LAW_SECTIONS = (
    "## The law",
    "## What it needs",
    "## When to choose it",
    "## Gains and how to pick them",
    "## Example",
)


def law_pages() -> list:
    return sorted((DOCS / "laws").glob("*.md"))


def test_every_registered_controller_has_a_law_page():
    table = (DOCS / "choosing.md").read_text()
    for name in CONTROLLERS:
        row = re.search(rf"^\| \[[^\]]+\]\((laws/[a-z-]+\.md)\) \| `{name}`", table, re.M)
        assert row, f"choosing.md has no row for the registered law {name!r}"
        assert (DOCS / row.group(1)).is_file(), f"{row.group(1)} (for {name!r}) does not exist"


@pytest.mark.parametrize("page", law_pages(), ids=lambda p: p.stem)
def test_law_page_has_every_section_an_example_and_a_generated_figure(page):
    text = page.read_text()
    for section in LAW_SECTIONS:
        assert section in text, f"{page.name} lacks the section {section!r}"
    includes = re.findall(r'--8<-- "docs/examples/([a-z_]+)\.py"', text)
    assert len(includes) == 1, f"{page.name} must include exactly one docs/examples script"
    name = includes[0]
    assert (DOCS / "examples" / f"{name}.py").is_file()
    assert f"<!-- results: {name} -->" in text, f"{page.name} does not show the run's results"
    assert f"](../assets/plots/{name}.png)" in text, f"{page.name} does not show its figure"


def test_every_example_is_shown_on_one_page():
    shown = [
        m for p in pages() for m in re.findall(r'--8<-- "docs/examples/(\w+)\.py"', p.read_text())
    ]
    assert sorted(shown) == docs_hook().example_names()


def test_no_figure_is_stored_in_the_repository():
    stored = [p for p in DOCS.rglob("*") if p.suffix.lower() in (".png", ".jpg", ".svg", ".gif")]
    assert not stored, f"figures must be generated at build time, not committed: {stored}"


def test_every_page_is_in_the_navigation_and_every_entry_exists():
    config = (ROOT / "mkdocs.yml").read_text()
    entries = set(re.findall(r":\s*([\w/-]+\.md)\s*$", config, re.M))
    sources = {str(p.relative_to(DOCS)) for p in pages()}
    generated = {f"api/{page}.md" for page in docs_hook().API_PAGES} | {"api/index.md"}
    assert sources - entries == set(), "pages missing from the nav of mkdocs.yml"
    assert entries - sources - generated == set(), "nav entries without a page"


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(DOCS)))
def test_code_blocks_are_of_a_kind_the_build_checks(page):
    hook = docs_hook()
    for block in hook.code_blocks(page.read_text()):
        where = f"{page.name}:{block.line}"
        assert block.language in hook.LANGUAGES, f"{where}: fence language {block.language!r}"
        if block.language == "bash":
            # Installation only: a roboctl command belongs in a console block, where it runs.
            for line in block.body.splitlines():
                assert not re.match(r"\s*(\S*/)?roboctl\s", line), f"{where}: {line}"
        if block.language == "console":
            lines = [line for line in block.body.splitlines() if line.strip()]
            assert lines, where
            assert all(line.startswith("$ roboctl ") for line in lines), where
        if block.language == "python" and hook.snippet_path(block) is None:
            compile(block.body, where, "exec")


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(DOCS)))
def test_scenario_blocks_validate(page):
    for block in docs_hook().code_blocks(page.read_text()):
        if block.language == "toml":
            Scenario.from_dict(tomllib.loads(block.body))


def test_code_block_finder_sees_indented_and_plain_fences():
    hook = docs_hook()
    text = "x\n```python\nprint(1)\n```\n\n!!! note\n    ```toml\n    a = 1\n    ```\n"
    blocks = hook.code_blocks(text)
    assert [(b.language, b.body, b.line) for b in blocks] == [
        ("python", "print(1)\n", 2),
        ("toml", "a = 1\n", 7),
    ]


def test_execute_page_runs_python_and_reports_the_failing_line(tmp_path):
    hook = docs_hook()
    page = "# t\n\n```python\nx = 2\nprint(x * 21)\n```\n\n```python\nraise ValueError('no')\n```\n"
    with pytest.raises(RuntimeError, match=r"page\.md:8: a python block failed: ValueError"):
        hook.execute_page(page, "page.md", tmp_path)
    shown = hook.execute_page(page.split("\n\n```python\nraise")[0], "page.md", tmp_path)
    assert "```text\n42\n```" in shown


def test_api_reference_covers_every_public_module():
    hook = docs_hook()
    covered = [name for page in hook.API_PAGES for name in hook.api_modules(page)]
    public = [name for name in hook.public_modules() if name != "roboctl"]
    assert sorted(covered) == sorted(public), "public modules missing from the API pages"
    assert len(covered) == len(set(covered)), "a module is documented twice"
    assert "::: roboctl.controllers.joint.pid" in hook.api_page("controllers")


def test_changelog_has_the_current_version_and_citation_its_required_keys():
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert re.search(rf"^## {re.escape(roboctl.__version__)}\b", changelog, re.M)
    citation = (ROOT / "CITATION.cff").read_text()
    for key in ("cff-version:", "message:", "title:", "authors:", "version:", "license:"):
        assert re.search(rf"^{key}", citation, re.M), f"CITATION.cff lacks {key}"
    assert f"version: {roboctl.__version__}" in citation

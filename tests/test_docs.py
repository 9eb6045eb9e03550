"""The README is a front page and the docs pages hold together: links resolve, the quick start's
test command is CI's, the README's loop runs, the bench's page has its block, and every training
run the results report trained with the hyperparameter file shipped for its algorithm and env."""

import json
import re
import shlex
from pathlib import Path

import pytest

from aecom_gym.baselines import dagger, training
from aecom_gym.studies.speed import block_span

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
# phrases that narrate history rather than state the present (history belongs in git log)
HISTORY = re.compile(r"\bthis session\b|\bused to rest\b|\brewrite\b|\bno longer\b|\btoday\b|"
                     r"\bearlier runs?\b|\bbefore the [\w-]+ (rewrite|change)\b", re.I)


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)  # no headings in code
    return {_slug(m) for m in re.findall(r"^#{1,6} (.+)$", text, flags=re.M)}


def _links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return [t for t in LINK.findall(text) if not re.match(r"[a-z]+:", t)]  # relative only


def test_readme_is_a_front_page():
    lines = README.read_text().splitlines()
    assert len(lines) <= 200, len(lines)


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    for target in _links(page):
        path, _, anchor = target.partition("#")
        file = (page.parent / path).resolve() if path else page
        assert file.exists(), f"{page.relative_to(ROOT)}: {target} -> {file} does not exist"
        if anchor and file.suffix == ".md":
            assert anchor in _anchors(file), f"{page.relative_to(ROOT)}: no heading #{anchor}"


@pytest.mark.parametrize("page", [README, *sorted((ROOT / "docs").glob("*.md"))],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_pages_state_the_present(page):
    text = page.read_text()
    assert not HISTORY.findall(text), HISTORY.findall(text)
    assert len(text.splitlines()) <= 500


def _ci_test_command() -> str:
    commands = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()
                if re.match(r"\s*\.venv/bin/python -m pytest -m \"not slow\"", line)]
    assert len(commands) == 1, commands
    return commands[0]


def test_readme_test_command_is_the_one_ci_runs():
    blocks = re.findall(r"```bash\n(.*?)```", README.read_text(), flags=re.S)
    test_lines = [line for block in blocks for line in block.splitlines() if "pytest" in line]
    assert len(test_lines) == 1, test_lines
    steps = [step.strip() for step in test_lines[0].split("&&")]
    assert steps[-1] == _ci_test_command()
    assert shlex.split(steps[-1])[:3] == [".venv/bin/python", "-m", "pytest"]
    # the setup before it is CI's too: the CPU torch wheel, then the dev extra at the versions
    # CI pinned
    assert steps[:3] == ["python3 -m venv .venv", ".venv/bin/pip install torch==2.13.0",
                         '.venv/bin/pip install -c constraints.txt -e ".[dev]"']
    ci = (ROOT / ".ci" / "run").read_text()
    assert '.venv/bin/pip install -q -c constraints.txt -e ".[dev]"' in ci


def test_readme_loop_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    loop = next(b for b in blocks if "gym.make(" in b)
    assert len(loop.strip().splitlines()) <= 8
    namespace: dict = {}
    exec(compile(loop, "README.md", "exec"), namespace)  # noqa: S102 (the README's own code)
    assert namespace["env"].unwrapped.obs_layout and "tension" in namespace["info"]


def test_performance_page_has_one_bench_block():
    start, stop = block_span((ROOT / "docs" / "performance.md").read_text())
    assert stop > start


# the run folders the results tables score (docs/results/<study>/training/<run>/config.json)
REPORTED_RUNS = sorted((ROOT / "docs" / "results").glob("*/training/*/config.json"))
# the overrides of the shipped table a study states in docs/results.md, with its command
STATED_OVERRIDES = {"budget": {"n_envs": 4, "n_steps": 512}}


@pytest.mark.parametrize("config", REPORTED_RUNS,
                         ids=lambda p: f"{p.parents[2].name}/{p.parent.name}")
def test_reported_runs_trained_with_the_shipped_hyperparameters(config):
    """A reader who re-runs a reported row with the shipped files gets the same settings."""
    run = json.loads(config.read_text())
    if run.get("algo") == "dagger":
        shipped = dagger.HYPERPARAMS  # its recorded args are argparse's strings
        common = set(shipped) & set(run["args"])
        assert common >= {"iterations", "episodes", "epochs", "net"}
        assert {k: run["args"][k] for k in common} == {k: str(shipped[k]) for k in common}
    else:
        shipped = training.load_hyperparams(run["algo"], run["env"])
        overrides = STATED_OVERRIDES.get(config.parents[2].name, {})
        assert run["hyperparams"] == shipped | overrides

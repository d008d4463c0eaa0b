"""Examples that cannot rot: the README's and the docs' YAML and shell blocks run.

Markers (an HTML comment on the line right above a fenced block; see
docs/internals/ci.md):

* `<!-- spec -->`            a complete spec: built with `rigc build` in a copy of specs/;
* `<!-- spec base=NAME -->`  a fragment merged into specs/NAME.yaml, then built;
* `<!-- file: PATH -->`, `<!-- append: PATH -->`  written into the page's folder;
* `<!-- syntax -->`          shown for its syntax only; `<!-- other -->` not a spec;
* `<!-- run -->` on a bash block outside the walkthroughs: run in a copy of specs/;
* `<!-- no-run -->`          set-up commands (installing rigc), never run here.

Every YAML block must carry one of the YAML markers. The README's and the
getting-started pages' bash blocks run in order, interleaved with their file
blocks, in a temporary folder, and every line must exit 0.
"""

from __future__ import annotations

import re
import shlex
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner

from rigc.cli import main

ROOT = Path(__file__).resolve().parents[1]
SPECS = ROOT / "specs"
PAGES = [ROOT / "README.md"] + sorted(
    p for p in (ROOT / "docs").rglob("*.md")
    if not {"_pending", "_hooks"} & set(p.relative_to(ROOT / "docs").parts))
WALKTHROUGHS = [ROOT / "README.md"] + sorted((ROOT / "docs/getting-started").glob("*.md"))
FENCE = re.compile(r"(?:^<!--\s*(?P<marker>[^\n]*?)\s*-->\n)?^```(?P<lang>[\w-]*)[^\n]*\n"
                   r"(?P<body>.*?)^```[ \t]*$", re.S | re.M)
YAML_MARKERS = re.compile(r"^(spec|spec base=[\w.-]+|file: \S+|append: \S+|syntax|other)$")
README_LIMIT = 10 * 1024


@dataclass(frozen=True)
class Block:
    page: Path
    index: int
    line: int
    lang: str
    marker: str
    body: str

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    text = page.read_text()
    out = []
    for i, m in enumerate(FENCE.finditer(text)):
        line = text.count("\n", 0, m.start("lang")) + 1
        out.append(Block(page, i, line, m.group("lang"), m.group("marker") or "",
                         m.group("body")))
    return out


ALL = [b for p in PAGES for b in blocks(p)]
YAML_BLOCKS = [b for b in ALL if b.lang == "yaml"]
SPEC_BLOCKS = [b for b in YAML_BLOCKS if b.marker.split(" ")[0] == "spec"]
RUN_BLOCKS = [b for b in ALL if b.lang == "bash" and b.marker == "run"
              and b.page not in WALKTHROUGHS]


def test_pages_have_examples():
    assert len(SPEC_BLOCKS) >= 5 and len(RUN_BLOCKS) >= 2
    assert any(b.marker.startswith("spec base=") for b in SPEC_BLOCKS)


@pytest.mark.parametrize("block", YAML_BLOCKS, ids=[b.id for b in YAML_BLOCKS])
def test_every_yaml_block_is_marked(block: Block):
    assert YAML_MARKERS.match(block.marker), (
        f"{block.id}: mark the YAML block as spec, spec base=NAME, file:/append: PATH, syntax "
        f"or other (got {block.marker!r})")


def merged(base: dict, fragment: dict) -> dict:
    """A fragment over a base spec: lists appended, mappings merged, other values replaced."""
    out = dict(base)
    for key, value in fragment.items():
        old = out.get(key)
        if isinstance(old, list) and isinstance(value, list):
            out[key] = old + value
        elif isinstance(old, dict) and isinstance(value, dict):
            out[key] = merged(old, value)
        else:
            out[key] = value
    return out


def spec_folder(tmp_path: Path) -> Path:
    """A copy of specs/ (meshes, sculpts, parts), so shipped files resolve."""
    folder = tmp_path / "specs"
    shutil.copytree(SPECS, folder)
    return folder


@pytest.mark.parametrize("block", SPEC_BLOCKS, ids=[b.id for b in SPEC_BLOCKS])
def test_spec_block_builds(block: Block, tmp_path: Path):
    folder = spec_folder(tmp_path)
    target = folder / f"doc_example_{block.index}.yaml"
    if block.marker == "spec":
        target.write_text(block.body)
    else:
        base = block.marker.split("=", 1)[1]
        data = merged(yaml.safe_load((SPECS / f"{base}.yaml").read_text()),
                      yaml.safe_load(block.body))
        target.write_text(yaml.safe_dump(data, sort_keys=False))
    result = CliRunner().invoke(main, ["build", str(target), "-o", str(tmp_path / "out")])
    assert result.exit_code == 0, f"{block.id}: {result.output}"
    assert (tmp_path / "out" / f"{target.stem}.rigc").is_file()


def walkthrough(page: Path) -> list[tuple[str, str, str]]:
    """(action, path or '', text) steps: file/append writes, then bash runs, in page order."""
    steps = []
    for b in blocks(page):
        if b.lang == "yaml" and b.marker.startswith(("file: ", "append: ")):
            action, path = b.marker.split(": ", 1)
            steps.append((action, path, b.body))
        elif b.lang == "bash" and b.marker != "no-run":
            steps.append(("run", "", b.body))
    return steps


def _unique_walkthroughs() -> dict[tuple, list[str]]:
    """Identical walkthroughs (the README's first rig is the first-rig page's) run once."""
    found: dict[tuple, list[str]] = {}
    for page in WALKTHROUGHS:
        steps = tuple(walkthrough(page))
        if any(a == "run" for a, _, _ in steps):
            found.setdefault(steps, []).append(str(page.relative_to(ROOT)))
    return found


WALKS = _unique_walkthroughs()


def run_commands(script: str, cwd: Path, monkeypatch) -> None:
    """Run a shell block line by line in `cwd`; each line must exit 0.

    `rigc ...` lines run through the CLI's own entry point in this process (the
    same code as the installed command, without a second of imports per line);
    any other line runs in bash.
    """
    monkeypatch.chdir(cwd)
    for line in script.splitlines():
        line = line.split(" #", 1)[0].strip()
        if not line:
            continue
        words = shlex.split(line)
        if words[0] == "rigc" and not set("|&;<>$`") & set(line):
            result = CliRunner().invoke(main, words[1:])
            if result.exception is not None and not isinstance(result.exception, SystemExit):
                raise result.exception
            assert result.exit_code == 0, f"{line}\nexit {result.exit_code}\n{result.output}"
        else:
            done = subprocess.run(["bash", "-e", "-c", line], cwd=cwd, capture_output=True,
                                  text=True, timeout=600)
            assert done.returncode == 0, f"{line}\nexit {done.returncode}\n{done.stderr}"


@pytest.mark.parametrize("steps", list(WALKS), ids=["+".join(v) for v in WALKS.values()])
def test_walkthrough_commands_exit_0(steps, tmp_path: Path, monkeypatch):
    for action, path, text in steps:
        if action == "run":
            run_commands(text, tmp_path, monkeypatch)
            continue
        target = (tmp_path / path).resolve()
        assert tmp_path in target.parents, path
        with target.open("w" if action == "file" else "a") as f:
            f.write(text)


@pytest.mark.parametrize("block", RUN_BLOCKS, ids=[b.id for b in RUN_BLOCKS])
def test_marked_commands_exit_0(block: Block, tmp_path: Path, monkeypatch):
    run_commands(block.body, spec_folder(tmp_path), monkeypatch)


def test_readme_is_a_short_front_door():
    readme = ROOT / "README.md"
    assert len(readme.read_bytes()) <= README_LIMIT
    headings = [line for line in readme.read_text().splitlines() if line.startswith("## ")]
    assert headings == ["## Set-up", "## Your first rig in five minutes", "## Commands",
                        "## Documentation"]


def test_readme_links_resolve():
    text = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert links
    for link in links:
        if "://" not in link:
            assert (ROOT / link).exists(), link


def test_readme_first_rig_is_the_getting_started_one():
    """The README's walkthrough is the first-rig page's, step for step (both are tested once)."""
    readme = walkthrough(ROOT / "README.md")
    page = walkthrough(ROOT / "docs/getting-started/first-rig.md")
    assert readme == page and readme


def test_wrist_twist_tutorial_numbers(tmp_path: Path):
    """The tutorial's measured claims: the course's rig jumps 7.2 cm between frames 25 and 26
    (the roll passes 180°); the twist node's largest jump is 0.46 cm (frames 1-12, 8°/frame)."""
    import numpy as np

    from rigc.api import load

    for action, path, text in walkthrough(ROOT / "docs/getting-started/wrist-twist.md"):
        if action == "file":
            (tmp_path / path).write_text(text)
    frames = np.arange(1.0, 49.0)
    jumps = {}
    for name in ("wrist_course", "wrist_node"):
        points = load(str(tmp_path / f"{name}.yaml")).evaluate(frames).meshes["arm"]
        per_frame = np.linalg.norm(np.diff(points, axis=0), axis=-1).max(axis=1)
        jumps[name] = (frames[int(per_frame.argmax())], float(per_frame.max()))
    assert jumps["wrist_course"][0] == 25.0 and round(jumps["wrist_course"][1], 1) == 7.2
    assert jumps["wrist_node"][0] <= 12.0 and round(jumps["wrist_node"][1], 2) == 0.46


def _guide_example(page: str, tmp_path: Path):
    """The first `spec base=` block of a guide, merged and loaded as a program."""
    from rigc.api import load

    block = next(b for b in blocks(ROOT / "docs/guides" / page)
                 if b.marker.startswith("spec base="))
    base = block.marker.split("=", 1)[1]
    data = merged(yaml.safe_load((SPECS / f"{base}.yaml").read_text()),
                  yaml.safe_load(block.body))
    path = spec_folder(tmp_path) / f"{page[:-3]}_example.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load(str(path))


def test_constraints_guide_example_aims_and_follows(tmp_path: Path):
    import numpy as np

    m = _guide_example("constraints.md", tmp_path).evaluate(np.array([1.0, 24.0, 48.0])).matrices
    x_axis = m["eye"][:, :3, 0] / np.linalg.norm(m["eye"][:, :3, 0], axis=-1, keepdims=True)
    to_target = m["look_at"][:, :3, 3] - m["eye"][:, :3, 3]
    to_target /= np.linalg.norm(to_target, axis=-1, keepdims=True)
    np.testing.assert_allclose(np.sum(x_axis * to_target, axis=-1), 1.0, atol=1e-12)
    # the prop keeps its rest offset from the wrist: (60, 140, 0) - (56, 140, 0) in wrist space
    offset = (np.linalg.inv(m["wrist"]) @ np.broadcast_to(m["prop"], m["wrist"].shape))[:, :3, 3]
    np.testing.assert_allclose(offset, [[4.0, 0.0, 0.0]] * 3, atol=1e-9)


def test_ik_guide_example_reaches_the_parented_handle(tmp_path: Path):
    import numpy as np

    m = _guide_example("ik.md", tmp_path).evaluate(np.array([1.0, 24.0, 48.0])).matrices
    ctrl = np.broadcast_to(m["arm_ctrl"], m["wrist"].shape)[:, :3, 3]
    np.testing.assert_allclose(ctrl[:2], [[48, 128, 8], [48, 150, 8]], atol=1e-9)
    np.testing.assert_allclose(m["wrist"][:2, :3, 3], ctrl[:2], atol=1e-6)  # ikBlend 1: reached
    np.testing.assert_allclose(m["wrist"][2, :3, 3], [56, 140, 0], atol=1e-6)  # ikBlend 0: FK rest


def test_main_job_command_runs(tmp_path: Path, monkeypatch):
    """The README's main job: its install half is what CI does; its rigc half runs here,
    from a folder laid out like the repository (specs/ beside out/)."""
    import numpy as np

    setup = [b for b in blocks(ROOT / "README.md") if b.lang == "bash" and b.marker == "no-run"]
    main_job = next(b.body.strip() for b in setup if "rigc bake" in b.body)
    install, command = (part.strip() for part in main_job.split("&&"))
    assert install == "python3 -m pip install -e ."
    spec_folder(tmp_path)
    run_commands(command, tmp_path, monkeypatch)
    with np.load(tmp_path / "out/arm_fk.npz") as baked:
        assert baked["arm_skin"].shape == (48, 228, 3) and baked["frames"][[0, -1]].tolist() == [1, 48]

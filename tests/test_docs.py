"""README.md and docs/*.md as a reader meets them: every page's commands run, every relative
link and picture resolves, every path a page names is in the tree, the layout table names the
tree, and .ci/run runs README's test command word for word.

Each page's code blocks run in order in a folder of the page's own (so a later block finds
what an earlier one made), as a user runs them: bash, `clapview` on PATH. A block is changed
or passed over only by an HTML comment just above it, which a reader does not see and which
must say why:

    <!-- docs-test: skip (REASON) -->               not run
    <!-- docs-test: replace "OLD" "NEW" (REASON) -->  run with OLD replaced by NEW (a quick
                                                     variant); OLD must be in the block
    <!-- docs-test: file NAME -->                    the block is written to NAME first

Blocks tagged `toml` are parsed whatever else is done with them; `text` blocks show output.
"""

import os
import re
import socket
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from markdown_it import MarkdownIt

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL = {"", "sh", "bash", "shell"}
DIRECTIVE = re.compile(r"<!--\s*docs-test:\s*(.*?)\s*-->", re.DOTALL)
BLOCK_TIMEOUT_S = 900


class Block:
    """A fenced code block of a page, with the docs-test directives just above it."""

    def __init__(self, page, token, directives):
        self.page, self.kind = page, token.info.strip().split(" ")[0]
        self.line = token.map[0] + 1
        self.text = token.content
        self.skip, self.file, self.replacements = None, None, []
        for directive in directives:
            skip = re.fullmatch(r"skip\s+\((.+)\)", directive, re.DOTALL)
            replace = re.fullmatch(r'replace\s+"([^"]+)"\s+"([^"]*)"\s+\((.+)\)', directive,
                                   re.DOTALL)
            file = re.fullmatch(r"file\s+(\S+)", directive)
            if skip:
                self.skip = skip[1]
            elif replace:
                self.replacements.append((replace[1], replace[2]))
            elif file:
                self.file = file[1]
            else:
                raise ValueError(f"{self}: a docs-test directive is `skip (REASON)`, "
                                 f'`replace "OLD" "NEW" (REASON)` or `file NAME`, with the '
                                 f"reason in parentheses: {directive!r}")

    def __str__(self):
        return f"{page_id(self.page)}:{self.line}"

    def script(self):
        """The block's text as run: each replacement made, each found in the text."""
        text = self.text
        for old, new in self.replacements:
            assert old in text, f"{self}: docs-test replaces {old!r}, no longer in the block"
            text = text.replace(old, new)
        return text


def tokens(page):
    return MarkdownIt("commonmark").enable("table").parse(page.read_text(encoding="utf-8"))


def blocks(page):
    found, directives = [], []
    for token in tokens(page):
        if token.type == "html_block" and DIRECTIVE.search(token.content):
            directives += DIRECTIVE.findall(token.content)
        elif token.type == "fence":
            found.append(Block(page, token, directives))
            directives = []
        elif directives:
            raise ValueError(f"{page_id(page)}:{token.map[0] + 1}: a docs-test "
                             f"directive must stand just above its code block")
    return found


def all_blocks():
    return [block for page in PAGES for block in blocks(page)]


def page_id(page):
    return str(page.relative_to(ROOT) if ROOT in page.parents else page)


def free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.parametrize("page", PAGES, ids=page_id)
def test_every_command_on_the_page_runs(page, tmp_path, session_gl_context, virtual_display):
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               XDG_CONFIG_HOME=str(tmp_path / "config"),  # `monitors save` writes there
               DISPLAY=virtual_display, DOCS_PORT=str(free_port()))
    page_blocks = blocks(page)
    for block in page_blocks:
        if block.kind == "toml":
            tomllib.loads(block.text)  # a malformed example fails here, with its line
        if block.file:
            (tmp_path / block.file).write_text(block.text, encoding="utf-8")
    for block in page_blocks:
        if block.skip or block.file or block.kind in ("toml", "text"):
            continue
        assert block.kind in SHELL, f"{block}: a `{block.kind}` block: run it, or skip it " \
                                    f"with the reason"
        result = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", block.script()],
                                cwd=tmp_path, env=env, capture_output=True, text=True,
                                timeout=BLOCK_TIMEOUT_S)
        assert result.returncode == 0, (f"{block} exited {result.returncode}:\n"
                                        f"{block.script()}\n{result.stdout[-2000:]}"
                                        f"{result.stderr[-3000:]}")


def test_most_commands_really_run():
    commands = [b for b in all_blocks() if b.kind in SHELL | {"python"} and not b.file]
    skipped = [b for b in commands if b.skip]
    assert len(commands) >= 10
    assert len(skipped) * 3 <= len(commands), [f"{b}: {b.skip}" for b in skipped]


def test_a_directive_without_its_reason_is_refused(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("<!-- docs-test: skip -->\n```\nclapview conditions\n```\n")
    with pytest.raises(ValueError, match="reason"):
        blocks(page)
    page.write_text("<!-- docs-test: replace \"a\" \"b\" -->\n```\nclapview a\n```\n")
    with pytest.raises(ValueError, match="reason"):
        blocks(page)
    page.write_text("<!-- docs-test: replace \"conditions\" \"motions\" (quicker) -->\n"
                    "```\nclapview conditions\n```\n")
    assert blocks(page)[0].script() == "clapview motions\n"
    page.write_text("<!-- docs-test: replace \"stimuli\" \"motions\" (quicker) -->\n"
                    "```\nclapview conditions\n```\n")
    with pytest.raises(AssertionError, match="no longer in the block"):
        blocks(page)[0].script()


def readme_block(containing):
    found = [b for b in blocks(ROOT / "README.md") if containing in b.text]
    assert len(found) == 1, f"README has {len(found)} code blocks with {containing!r}"
    return found[0].text.strip()


def test_readmes_two_commands_make_and_use_a_virtual_environment():
    """Debian's Python refuses `pip install` outside one (PEP 668)."""
    for command in (readme_block("clapview export"), readme_block("pytest")):
        steps = [step.strip() for step in command.split("&&")]
        assert steps[:2] == ["python3 -m venv .venv", ". .venv/bin/activate"], command
        assert steps[2].startswith("pip install "), command


def test_ci_runs_readmes_test_command_word_for_word():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert readme_block("pytest") in ci


def test_readmes_system_packages_are_the_ones_ci_installs():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    ci_packages = set(re.search(r"apt-get install ([^>]*)>", ci)[1].replace("\\", " ").split())
    ci_packages -= {"-y", "-q", "--no-install-recommends"}
    readme = re.sub(r"\s+", " ", (ROOT / "README.md").read_text(encoding="utf-8"))
    lines = [set(line.split()) for line in re.findall(r"`apt-get install ([^`]*)`", readme)]
    assert len(lines) == 2, "README names an apt-get line for the main job, one for the tests"
    main_job, tests = lines
    assert tests == ci_packages
    assert "python3-venv" in main_job and main_job < tests


def slug(heading):
    """The anchor GitHub gives a heading."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(page):
    found, parsed = set(), tokens(page)
    for opening, inline in zip(parsed, parsed[1:]):
        if opening.type == "heading_open":
            found.add(slug("".join(child.content for child in inline.children)))
    return found


def links(page):
    for token in tokens(page):
        for child in token.children or ():
            target = child.attrs.get("href") or child.attrs.get("src")
            if child.type in ("link_open", "image") and target:
                yield target


@pytest.mark.parametrize("page", PAGES, ids=page_id)
def test_every_relative_link_resolves(page):
    checked = 0
    for target in links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        resolved = (page.parent / path).resolve() if path else page
        assert resolved.exists(), f"{page_id(page)}: {target} is not there"
        assert ROOT in resolved.parents or resolved == ROOT, f"{page_id(page)}: {target}"
        if anchor:
            assert resolved.suffix == ".md" and anchor in anchors(resolved), \
                f"{page_id(page)}: no heading #{anchor} in {resolved.relative_to(ROOT)}"
        checked += 1
    assert checked or page.name != "README.md"


def test_the_link_check_can_fail(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# A page\n\n[there](page.md#a-page) [gone](missing.md) ![](gone.png)\n")
    assert list(links(page)) == ["page.md#a-page", "missing.md", "gone.png"]
    assert anchors(page) == {"a-page"}


# folders the pages name that are made, not shipped: by `pip install .`, by a failed image test
MADE = {"clapview/data/", "tests/failures/"}


@pytest.mark.parametrize("page", PAGES, ids=page_id)
def test_every_path_the_page_names_is_there(page):
    """A file or folder of the tree named in a code span (`clapview/render/gl.py`): moved or
    renamed, the page must follow."""
    named = re.findall(r"`((?:clapview|tests|benchmarks|tools|docs|shaders|stimuli)/[^`\s]*)`",
                       page.read_text(encoding="utf-8"))
    gone = [path for path in named if path not in MADE and not list(ROOT.glob(path.rstrip("/")))]
    assert gone == [], f"{page_id(page)} names what is not in the tree"


def test_every_docs_page_is_linked_from_readme():
    linked = {(ROOT / target.partition("#")[0]).resolve() for target in links(ROOT / "README.md")}
    assert [p for p in PAGES[1:] if p not in linked] == []


def layout_rows():
    """docs/layout.md's table, a row at a time: the paths its first column names (a bare
    name in the folder of the cell's first path) and the code spans of its third."""
    parsed = tokens(ROOT / "docs" / "layout.md")
    body = parsed[next(i for i, t in enumerate(parsed) if t.type == "tbody_open"):]
    rows, cells = [], []
    for token in body:
        if token.type == "inline":
            cells.append([c.content for c in token.children if c.type == "code_inline"])
        elif token.type == "tr_close":
            rows.append(cells)
            cells = []
        elif token.type == "tbody_close":
            break
    result = []
    for first, _layer, holds in rows:
        base = Path(first[0]).parent
        result.append(([Path(first[0])] + [Path(n) if "/" in n else base / n for n in first[1:]],
                       holds))
    return result


def test_the_layout_table_names_the_tree():
    rows = layout_rows()
    named = {ROOT / p for paths, _ in rows for p in paths}
    for path in named:
        assert path.exists(), f"docs/layout.md names {path.relative_to(ROOT)}, not in the tree"
    tracked = {ROOT / p.split("/")[0] for p in subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()}
    package = {p for p in (ROOT / "clapview").iterdir()
               if p.name not in ("__init__.py", "__main__.py", "__pycache__", "data")}
    top = {p for p in tracked | {ROOT / "docs"}
           if p.is_dir() and not p.name.startswith(".") and p.name != "clapview"}
    assert sorted(str(p.relative_to(ROOT)) for p in (package | top) - named) == []
    for paths, files in rows:
        folder = ROOT / paths[0]
        if not folder.is_dir() or folder.parent != ROOT / "clapview":
            continue
        modules = {p.name for p in folder.glob("*.py") if p.name != "__init__.py"}
        mentioned = {f for f in files if f.endswith(".py") and "/" not in f}
        assert sorted(modules - mentioned) == [], f"{paths[0]}/ has modules its row does not name"
        assert sorted(mentioned - modules) == [], f"{paths[0]}/'s row names modules not there"

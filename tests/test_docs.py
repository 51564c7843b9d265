"""The documentation's cross-references resolve.

Every relative link and ``#anchor`` in README.md, docs/*.md and data/*/README.md points at a file
that exists and, for a Markdown target, at a heading it has (anchors made the way GitHub makes
them). Every reference by section name, such as ``README, "Real data"`` or ``docs/prior.md,
"The latent's authority"``, in the code, params and docs names a heading of that file. The two
README sections that the code and params send readers to are checked for what they name:
params keys, repository paths and stage names. And the project speaks of itself: no README,
doc, params comment, docstring or comment tells how it was made (sessions, issue numbers).
"""

from __future__ import annotations

import fnmatch
import re
import urllib.parse
from pathlib import Path

import pytest
import yaml
from conftest import resolve_dvc_template

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MARKDOWN = [README, *sorted((ROOT / "docs").rglob("*.md")),
            *sorted((ROOT / "data").glob("*/README.md"))]
# Where references by section name are looked for (tests/ is left out: its strings are examples)
REFERENCE_SOURCES = [*MARKDOWN, *sorted(ROOT.glob("params*.yaml")), ROOT / "dvc.yaml",
                     ROOT / "Makefile", ROOT / ".ci" / "run",
                     *sorted((ROOT / "pdc").rglob("*.py")), *sorted((ROOT / "pdc").rglob("*.json")),
                     *sorted((ROOT / "stages").glob("*.py")),
                     *sorted((ROOT / "benchmarks").glob("*.py"))]

_FENCE = re.compile(r"^\s*(```|~~~)")
_HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
_INLINE_CODE = re.compile(r"`[^`\n]*`")
_LINK = re.compile(r"!?\[(?P<text>[^\]]*)\]\(\s*<?(?P<target>[^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
_REF_DEF = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(?P<target>\S+?)>?(?:\s+\"[^\"]*\")?\s*$",
                      re.MULTILINE)
_HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"")
_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:|^//")
# README, "X" / README, 'X' / the README ("X") / README's "X" / docs/prior.md, "X"
_SECTION_REF = re.compile(
    r"(?P<file>README(?:\.md)?|docs/[\w.-]+\.md)(?:'s)?"
    r"(?:,\s*|\s+\(\s*|\s+section\s+|(?<='s)\s+)"
    r"(?P<q>[\"'])(?P<name>[^\n]+?)(?P=q)")


def _without_fences(text: str) -> list[str]:
    """The lines of a Markdown text with fenced code blocks blanked (line numbers kept)."""
    out, fenced = [], False
    for line in text.splitlines():
        if _FENCE.match(line):
            fenced = not fenced
            out.append("")
        else:
            out.append("" if fenced else line)
    return out


def _plain(heading: str) -> str:
    """A heading's rendered text: links reduced to their text, code and emphasis marks gone."""
    heading = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)
    return heading.replace("`", "").replace("**", "").strip()


def github_anchor(heading: str) -> str:
    """GitHub's anchor for a heading: lowercase, punctuation other than hyphens and underscores
    removed, spaces to hyphens."""
    text = _plain(heading).replace("*", "").lower()
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def headings(path: Path) -> list[str]:
    return [_plain(m.group(2)) for line in _without_fences(path.read_text(encoding="utf-8"))
            if (m := _HEADING.match(line))]


def anchors(path: Path) -> set[str]:
    """Every anchor a Markdown file has: one per heading (repeats get -1, -2, ... as on GitHub)
    and explicit <a name/id> tags."""
    seen: dict[str, int] = {}
    out = set()
    lines = _without_fences(path.read_text(encoding="utf-8"))
    for line in lines:
        m = _HEADING.match(line)
        if m:
            a = github_anchor(m.group(2))
            n = seen.get(a, 0)
            seen[a] = n + 1
            out.add(a if n == 0 else f"{a}-{n}")
    out.update(_HTML_ANCHOR.findall("\n".join(lines)))
    return out


def links(path: Path) -> list[tuple[int, str]]:
    """(line, target) of every Markdown link and image of a file, outside code."""
    lines = [_INLINE_CODE.sub("", line) for line in _without_fences(
        path.read_text(encoding="utf-8"))]
    text = "\n".join(lines)
    found = [(text.count("\n", 0, m.start()) + 1, m.group("target"))
             for m in _LINK.finditer(text)]
    found += [(text.count("\n", 0, m.start()) + 1, m.group("target"))
              for m in _REF_DEF.finditer(text)]
    return found


def broken_links(path: Path) -> list[str]:
    out = []
    for line, target in links(path):
        if _SCHEME.match(target):
            continue  # a web address: not checked offline
        rel, _, anchor = urllib.parse.unquote(target).partition("#")
        dest = path if not rel else (ROOT / rel.lstrip("/") if rel.startswith("/")
                                     else path.parent / rel)
        where = f"{path.relative_to(ROOT)}:{line}: ({target})"
        if not dest.exists():
            out.append(f"{where} {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest}"
                       " does not exist")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            out.append(f"{where} no heading with anchor #{anchor} in "
                       f"{dest.relative_to(ROOT)}")
    return out


def section_references() -> list[tuple[str, int, Path, str]]:
    """(source file, line, target Markdown file, section name) of every reference by name."""
    out = []
    for src in REFERENCE_SOURCES:
        if not src.is_file():
            continue
        text = src.read_text(encoding="utf-8").replace("\u201c", '"').replace("\u201d", '"')
        for m in _SECTION_REF.finditer(text):
            name = m.group("file")
            target = README if name.startswith("README") else ROOT / name
            out.append((str(src.relative_to(ROOT)), text.count("\n", 0, m.start()) + 1, target,
                        m.group("name").strip()))
    return out


def names_section(name: str, titles: list[str]) -> bool:
    """A reference names a heading when it is the heading, or the heading up to a subtitle
    ("Training the motion imitator" for "Training the motion imitator (PHC-X)", "The latent's
    authority" for "The latent's authority: what ...")."""
    name = name.casefold()
    return any(t.casefold() == name or t.casefold().startswith((name + " (", name + ":"))
               for t in titles)


def test_github_anchor_rules():
    assert github_anchor("Sharing cached artifacts (DVC remote)") == \
        "sharing-cached-artifacts-dvc-remote"
    assert github_anchor("The latent's authority: what a task policy can do with it") == \
        "the-latents-authority-what-a-task-policy-can-do-with-it"
    assert github_anchor("`data/processed/objects/` (stage `extract_pregrasps`)") == \
        "dataprocessedobjects-stage-extract_pregrasps"
    assert github_anchor("Scaling out: many processes, GPUs, machines") == \
        "scaling-out-many-processes-gpus-machines"


@pytest.mark.parametrize("path", MARKDOWN, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_linksresolve_dvc_template(path):
    assert not broken_links(path), "broken links:\n" + "\n".join(broken_links(path))


def test_links_are_found():
    """The link parser sees the links (so the test above cannot pass by finding none)."""
    targets = [t for _, t in links(README)]
    assert "docs/objects.md" in targets
    assert any(t.startswith("docs/") and "#" in t for t in targets)
    assert "docs/experiments/README.md" in targets
    assert any(t.endswith(".png") for t in targets)


def test_section_references_name_existing_headings():
    refs = section_references()
    # the references the code and params make to the README's data section are all seen
    real_data = {src for src, _, target, name in refs if target == README and name == "Real data"}
    expected = {"params.yaml", "data/raw/README.md", "pdc/data/build_library.py",
                "pdc/data/pregrasp_build.py", "pdc/tools/dvc_setup.py"}
    assert expected <= real_data, ("no reference to the README's \"Real data\" found in "
                                   f"{sorted(expected - real_data)}")
    bad = []
    for src, line, target, name in refs:
        if not target.is_file():
            bad.append(f"{src}:{line}: {target.relative_to(ROOT)} does not exist")
        elif not names_section(name, headings(target)):
            bad.append(f"{src}:{line}: no section \"{name}\" in {target.relative_to(ROOT)}")
    assert not bad, "references to missing sections:\n" + "\n".join(bad)


# -- the two sections the code sends readers to: what they name exists -------------------------
def readme_section(title: str) -> str:
    lines = README.read_text(encoding="utf-8").splitlines()
    start = lines.index(f"## {title}")
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("## ")),
               len(lines))
    return "\n".join(lines[start + 1:end])


SECTIONS = ("Real data", "Sharing cached artifacts (DVC remote)")


def test_readme_has_the_data_and_remote_sections():
    titles = headings(README)
    for title in SECTIONS:
        assert title in titles, f"README.md has no section '## {title}'"
    order = [titles.index(t) for t in ("The pipeline", *SECTIONS)]
    assert order == sorted(order)


def _has_key(params: dict, dotted: str) -> bool:
    node = params
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def pipeline_paths(params: dict) -> set[str]:
    """Every path dvc.yaml names as a stage's dependency or output (templates filled)."""
    out = set()
    for stage in yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"].values():
        for key in ("deps", "outs", "metrics", "plots"):
            for entry in stage.get(key, []):
                for path in (entry if isinstance(entry, dict) else {entry: None}):
                    out.add(resolve_dvc_template(path, params).rstrip("/"))
    return out


def git_ignored_patterns() -> list[str]:
    """The root .gitignore's anchored patterns (``/models/*_cpu/`` -> ``models/*_cpu``)."""
    path = ROOT / ".gitignore"
    lines = path.read_text().splitlines() if path.is_file() else []
    return [line.strip().strip("/") for line in lines if line.strip().startswith("/")]


def named_path_exists(path: str, params: dict) -> bool:
    """A path a section names is in the repository, is a pipeline dependency or output (or
    inside one), or is a git-ignored place for the user's own files (the real data sets, the
    long runs' folders) or the .dvc file of one."""
    path = path.rstrip("/")
    if (ROOT / path).exists():
        return True
    known = pipeline_paths(params)
    if any(path == k or path.startswith(k + "/") for k in known):
        return True
    bare = path.removesuffix(".dvc")
    return any(fnmatch.fnmatch(bare, pattern) or bare.startswith(pattern + "/")
               for pattern in git_ignored_patterns())


def _module_exists(module: str) -> bool:
    base = ROOT / Path(*module.split("."))
    return base.with_suffix(".py").is_file() or (base / "__main__.py").is_file()


@pytest.mark.parametrize("title", SECTIONS)
def test_section_names_real_keys_paths_and_stages(title):
    text = readme_section(title)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    paper = yaml.safe_load((ROOT / "params-paper.yaml").read_text())
    stages = set(yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"])
    bad = []
    for token in re.findall(r"`([^`\n]+)`", text):
        # params keys: section.key[.key] (or "section.key: value")
        key = token.split(":")[0].strip()
        if re.fullmatch(r"[a-z_]+(\.[a-z_]+)+", key) and key.split(".")[0] in params:
            if not (_has_key(params, key) or _has_key(paper, key)):
                bad.append(f"params key {key}")
        # repository paths (placeholders and globs aside; results a long run writes aside)
        head = token.split()[0].rstrip(":,")
        if "<" in head or "*" in head or head.startswith("docs/results/"):
            continue
        if re.match(r"(pdc|stages|docs|benchmarks|tests|data|models|checkpoints|metrics)/"
                    r"|params[-\w]*\.yaml$|dvc\.yaml$", head):
            if not named_path_exists(head, params):
                bad.append(f"path {head}")
    # stage names after dvc repro / pull / push (options and paths aside)
    for cmd in re.findall(r"dvc (?:repro|pull|push)([^`\n#&;|]*)", text):
        for word in cmd.split():
            if not word.startswith("-") and "/" not in word and "." not in word \
                    and word not in stages:
                bad.append(f"stage {word}")
    for module in re.findall(r"python -m ([\w.]+)", text):
        if not _module_exists(module):
            bad.append(f"module {module}")
    assert not bad, f"README '{title}' names what does not exist: {bad}"


# -- the project speaks of itself ---------------------------------------------------------------
# How the project was made is not part of it: a study is a record under docs/experiments/ with
# its date and commit, a result names its file. Identifiers are not words: ``distributed.session(``
# and ``"session"`` (a name in code or a docstring that names it) pass.
_HISTORY = re.compile(r"(?i)(?<![.\w\"'`])session(?![(\w\"`])|\bsessions\b|\bissues? #?\d")
HISTORY_SOURCES = [README, *sorted((ROOT / "docs").rglob("*.md")), *sorted(ROOT.glob("params*.yaml")),
                   *sorted(p for p in (ROOT / "pdc").rglob("*")
                           if p.suffix in {".py", ".json", ".md", ".yaml", ".txt"})]


def history_words(path: Path) -> list[str]:
    """``file:line: text`` of every line of ``path`` that speaks of sessions or issue numbers."""
    text = path.read_text(encoding="utf-8", errors="replace")
    return [f"{path.relative_to(ROOT)}:{i}: {line.strip()[:120]}"
            for i, line in enumerate(text.splitlines(), 1) if _HISTORY.search(line)]


def test_history_words_are_found_and_identifiers_are_not():
    for said in ("the ninth session's run", "Sessions 2-4", "(issue 20, docs/gpu_backend.md)",
                 "Issue 18's target", "issues 7 and 8", "issue #46"):
        assert _HISTORY.search(said), said
    for code in ("with distributed.session(backend='auto'):", 'def session(backend: str):',
                 '__all__ = ["resolve_backend", "session"]', "run it inside ``session(cfg.",
                 "an issue with the mesh", "obsession"):
        assert not _HISTORY.search(code), code


def test_the_project_speaks_of_itself():
    """README.md, docs/, params*.yaml and pdc/ say what the project is and does, not how it was
    made: no sessions, no issue numbers."""
    assert len(HISTORY_SOURCES) > 50  # the glob sees the library
    bad = [hit for path in HISTORY_SOURCES if path.is_file() for hit in history_words(path)]
    assert not bad, ("sessions or issue numbers (name the study's record in docs/experiments/, "
                     "or the date and commit, instead):\n" + "\n".join(bad))

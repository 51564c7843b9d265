"""Each stage's library deps in ``dvc.yaml``, from the imports of the code the stage runs.

    python -m pdc.tools.stage_deps --check   # every stage whose pdc/ deps differ: nothing if right
    python -m pdc.tools.stage_deps --write   # rewrite every stage's pdc/ deps in dvc.yaml

A stage runs its script (``stages/<name>.py``, or ``python -m pdc.<module>``, read from its
``cmd``) and every module of ``pdc/`` that the script imports, directly or through other
modules: imports at module level and inside functions alike, relative ones included, each
module's parent packages (their ``__init__.py`` runs first), and the data files beside a
module that its source names (``paper_figures.json``). That closure is what the stage's deps
must hold, no more and no less, so that a change to a library file reruns exactly the stages
that run it (STYLE.md rule 3). ``--write`` lists a folder instead of its files where the
closure holds every file in it; it keeps the deps outside ``pdc/`` (data, models, other
stages' outputs) as they are, after the script. ``--check`` prints one line per file a stage
runs but does not list (``missing``) or lists but does not run (``not run``), and exits 1 if
there is any.
"""

from __future__ import annotations

import argparse
import ast
import re
import sys
from pathlib import Path

import yaml

PACKAGE = "pdc"
IGNORED = {"__pycache__"}
_SCRIPT = re.compile(r"(?:^|\s)(stages/[\w/.-]+\.py)")
_MODULE = re.compile(r"(?:^|\s)-m\s+(pdc(?:\.\w+)*)")


def _module_path(root: Path, dotted: str) -> Path | None:
    """``pdc/a/b.py`` or ``pdc/a/b/__init__.py`` (relative to ``root``) of module ``a.b``."""
    base = Path(*dotted.split("."))
    for rel in (base.with_suffix(".py"), base / "__init__.py"):
        if (root / rel).is_file():
            return rel
    return None


def _module_name(rel: Path) -> str:
    parts = rel.with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(source: str, module: str, is_package: bool) -> set[str]:
    """Every ``pdc`` module name that ``source`` (module ``module``) may import, anywhere in
    it: ``import a.b``, ``from a import b`` (``a`` and, where it is a module, ``a.b``) and
    relative imports resolved against the module's package."""
    package = module if is_package else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            names.add(base)
            names.update(f"{base}.{a.name}" for a in node.names if a.name != "*")
    return {n for n in names if n == PACKAGE or n.startswith(PACKAGE + ".")}


def _parents(rel: Path) -> list[Path]:
    """The ``__init__.py`` of every package above module file ``rel``."""
    dirs = rel.parent.parts
    return [Path(*dirs[:i], "__init__.py") for i in range(1, len(dirs) + 1)]


def _resources(root: Path, rel: Path, source: str) -> set[Path]:
    """Files beside module ``rel`` that are not Python and that its source names."""
    folder = root / rel.parent
    return {p.relative_to(root) for p in folder.iterdir()
            if p.is_file() and p.suffix not in (".py", ".pyc") and p.name in source}


def closure(root: Path, entry: Path) -> set[Path]:
    """The files of ``pdc/`` (relative to ``root``) that running ``entry`` (a script or a
    module file under ``root``) loads: see the module docstring."""
    root = Path(root)
    seen: set[Path] = set()
    todo = [Path(entry)]
    if (root / entry).resolve().is_relative_to((root / PACKAGE).resolve()):
        todo += _parents(Path(entry))
    while todo:
        rel = todo.pop()
        if rel in seen:
            continue
        seen.add(rel)
        source = (root / rel).read_text()
        inside = rel.parts[0] == PACKAGE
        module = _module_name(rel) if inside else "__main__"
        for name in imported_modules(source, module, rel.name == "__init__.py"):
            found = _module_path(root, name)
            if found is not None:
                todo += [found, *_parents(found)]
        if inside:
            seen.update(_resources(root, rel, source))
    return {p for p in seen if p.parts[0] == PACKAGE}


def stage_entries(cmd: str | list) -> list[Path]:
    """The scripts and ``-m`` modules a stage's command runs."""
    text = " ".join(cmd) if isinstance(cmd, list) else str(cmd)
    found = [Path(s) for s in _SCRIPT.findall(text)]
    found += [Path(*m.split(".")).with_suffix(".py") for m in _MODULE.findall(text)]
    return found


def _files_under(root: Path, rel: Path) -> set[Path]:
    path = root / rel
    if path.is_file():
        return {rel}
    if not path.is_dir():
        return set()
    return {p.relative_to(root) for p in path.rglob("*") if p.is_file()
            and not IGNORED & set(p.relative_to(root).parts) and p.suffix != ".pyc"}


def compress(root: Path, files: set[Path]) -> list[str]:
    """``files`` as dvc.yaml deps: a folder of ``pdc/`` in place of its files where ``files``
    holds every file under it (the topmost such folder), sorted."""
    out, covered = [], set()
    for rel in sorted(files):
        if rel in covered:
            continue
        best = None
        for i in range(1, len(rel.parts)):
            folder = Path(*rel.parts[:i])
            if folder.parts[0] == PACKAGE and folder != Path(PACKAGE) \
                    and _files_under(root, folder) <= files:
                best = folder
                break
        chosen = best or rel
        covered |= _files_under(root, chosen)
        out.append(chosen.as_posix())
    return sorted(set(out))


def _is_library(dep: str) -> bool:
    return dep == PACKAGE or dep.startswith(PACKAGE + "/")


def wanted_deps(root: Path, stage: dict) -> tuple[list[str], list[str]]:
    """(the stage's entry scripts, its ``pdc/`` deps as ``--write`` lists them)."""
    entries = stage_entries(stage.get("cmd", ""))
    files = set().union(*(closure(root, e) for e in entries)) if entries else set()
    scripts = [e.as_posix() for e in entries if not _is_library(e.as_posix())]
    return scripts, compress(root, files)


def check(root: Path, dvc_yaml: str) -> list[str]:
    """One line per file of ``pdc/`` a stage of ``dvc_yaml`` runs but does not list, or lists
    but does not run, and per entry script not listed; empty when every stage is right."""
    root = Path(root)
    out = []
    for name, stage in (yaml.safe_load(dvc_yaml).get("stages") or {}).items():
        entries = stage_entries(stage.get("cmd", ""))
        if not entries:
            continue
        deps = [str(d) for d in stage.get("deps") or []]
        needed = set().union(*(closure(root, e) for e in entries))
        listed = set().union(set(), *(_files_under(root, Path(d)) for d in deps
                                      if _is_library(d)))
        out += [f"{name}: missing {p.as_posix()}" for p in sorted(needed - listed)]
        out += [f"{name}: not run {p.as_posix()}" for p in sorted(listed - needed)]
        out += [f"{name}: missing {e.as_posix()}" for e in entries
                if not _is_library(e.as_posix()) and e.as_posix() not in deps]
    return out


_STAGE = re.compile(r"^  ([\w-]+):\s*(#.*)?$")
_DEPS = re.compile(r"^    deps:\s*(#.*)?$")
_ITEM = re.compile(r"^      - (\S+)(.*)$")


def rewrite(root: Path, dvc_yaml: str) -> str:
    """``dvc_yaml`` with every stage's deps: its entry scripts, its ``pdc/`` closure
    (``compress``ed), then its other deps in their order; every other line as it was."""
    stages = yaml.safe_load(dvc_yaml).get("stages") or {}
    lines = dvc_yaml.splitlines(keepends=True)
    out, i, current = [], 0, None
    while i < len(lines):
        line = lines[i]
        m = _STAGE.match(line)
        if m:
            current = m.group(1)
        if current in stages and _DEPS.match(line) and stage_entries(stages[current].get("cmd", "")):
            out.append(line)
            i += 1
            items = []
            while i < len(lines) and _ITEM.match(lines[i]):
                items.append(_ITEM.match(lines[i]))
                i += 1
            scripts, library = wanted_deps(root, stages[current])
            others = [m.group(1) + m.group(2).rstrip() for m in items
                      if not _is_library(m.group(1)) and m.group(1) not in scripts]
            out += [f"      - {d}\n" for d in [*scripts, *library, *others]]
            continue
        out.append(line)
        i += 1
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="print what differs; exit 1 if any")
    mode.add_argument("--write", action="store_true", help="rewrite the deps in --dvc-yaml")
    parser.add_argument("--dvc-yaml", type=Path, default=Path("dvc.yaml"))
    parser.add_argument("--root", type=Path, default=Path("."),
                        help="the repository (where pdc/ and stages/ are)")
    args = parser.parse_args(argv)
    text = args.dvc_yaml.read_text()
    if args.write:
        new = rewrite(args.root, text)
        if new != text:
            args.dvc_yaml.write_text(new)
        return 0
    problems = check(args.root, text)
    for line in problems:
        print(line)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())

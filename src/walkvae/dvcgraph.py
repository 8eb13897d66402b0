"""The code deps of every DVC stage, generated from the import closure of its script.

A stage's script (``pipelines/<stage>.py``, named in its ``cmd``) runs every ``walkvae`` module it
imports, directly or through other walkvae modules (imports inside functions included: a stage may reach
them), the ``__init__`` of every package on the way (unless empty), and the data files those modules read by a literal
path (a yaml shipped beside a module, ``"conf" / "rig"``). Those files are the stage's code deps; the
data and ``${...}`` deps in ``dvc.yaml`` are written by hand and kept as they are.

    python -m walkvae.dvcgraph --check   # exit 1 and list the differences when dvc.yaml is stale
    python -m walkvae.dvcgraph --write   # rewrite the code deps of every stage in dvc.yaml

Found statically (:mod:`ast`), so nothing is imported or run; a module named only in a string
(``importlib.import_module``, a Hydra ``_target_``) is not seen.
"""

from __future__ import annotations

import argparse
import ast
import re
import sys
from dataclasses import dataclass
from pathlib import Path

PACKAGE = "walkvae"
DATA_SUFFIXES = {".yaml", ".yml", ".json", ".tsv", ".txt", ".npz"}
CODE_PREFIXES = ("pipelines/", "src/", "conf/")  # a dvc.yaml dep starting so is generated
# composed into params.yaml, whose values DVC tracks as params; no stage reads it (walkvae.config names it
# only to recognise a project folder)
COMPOSED = {"conf/config.yaml"}
SCRIPT = re.compile(r"\bpython3?\s+(pipelines/[\w/]+\.py)")


def module_file(src: Path, module: str) -> Path | None:
    """``src/walkvae/a/b.py`` or ``src/walkvae/a/b/__init__.py`` for ``walkvae.a.b``, else ``None``."""
    base = src.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def module_name(src: Path, path: Path) -> str:
    parts = list(path.relative_to(src).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported_modules(tree: ast.AST, src: Path, this: str | None) -> set[str]:
    """walkvae modules an ast imports: ``import walkvae.a``, ``from walkvae.a import b`` (``b`` when it is
    a submodule), relative imports resolved against ``this``."""
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level and this:
                package = this.split(".") if is_package(src, this) else this.split(".")[:-1]
                package = package[: len(package) - node.level + 1]
                base = ".".join([*package, *([base] if base else [])])
            names = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for name in names:
            if (name == PACKAGE or name.startswith(PACKAGE + ".")) and module_file(src, name):
                found.add(name)
    return found


def is_package(src: Path, module: str) -> bool:
    return (src.joinpath(*module.split(".")) / "__init__.py").is_file()


def path_literals(tree: ast.AST) -> set[str]:
    """String constants, and ``"a" / "b"`` chains of them joined as ``a/b``."""
    found = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    for node in ast.walk(tree):
        if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div):
            parts, cur = [], node
            while isinstance(cur, ast.BinOp) and isinstance(cur.op, ast.Div):
                if isinstance(cur.right, ast.Constant) and isinstance(cur.right.value, str):
                    parts.append(cur.right.value)
                cur = cur.left
            if isinstance(cur, ast.Constant) and isinstance(cur.value, str):
                parts.append(cur.value)
            if len(parts) > 1:
                found.add("/".join(reversed(parts)))
    return found


def data_files(tree: ast.AST, path: Path, root: Path) -> set[Path]:
    """Files a module names by a literal: one beside it (a shipped yaml), or a path under ``conf/``."""
    out = set()
    for text in path_literals(tree):
        if not text or len(text) > 200 or "\n" in text or " " in text:
            continue
        beside = path.parent / text
        if Path(text).suffix in DATA_SUFFIXES and beside.is_file():
            out.add(beside)
        if text.startswith("conf/") and text not in COMPOSED and (root / text).exists():
            out.add(root / text)
    return out


@dataclass(frozen=True)
class Closure:
    modules: tuple[str, ...]
    files: tuple[Path, ...]  # the script, the modules' files, the data files they read


def import_closure(script: Path, root: Path) -> Closure:
    """Every walkvae module ``script`` runs (transitively) and the files they are made of or read."""
    src = root / "src"
    todo = [(script, None)]
    seen_files: set[Path] = set()
    modules: set[str] = set()
    data: set[Path] = set()
    while todo:
        path, name = todo.pop()
        if path in seen_files:
            continue
        seen_files.add(path)
        tree = ast.parse(path.read_text(), str(path))
        data |= data_files(tree, path, root)
        for mod in imported_modules(tree, src, name):
            parts = mod.split(".")
            for i in range(1, len(parts) + 1):  # importing a.b.c runs a/__init__ and a/b/__init__ first
                parent = ".".join(parts[:i])
                file = module_file(src, parent)
                if file is not None and parent not in modules:
                    modules.add(parent)
                    todo.append((file, parent))
    # an empty __init__.py runs nothing (and DVC warns about an empty dep); it appears once it has code
    files = {f for f in seen_files if f.stat().st_size} | data
    return Closure(tuple(sorted(modules)), tuple(sorted(files)))


def import_graph(src: Path) -> dict[str, set[str]]:
    """Every walkvae module under ``src`` -> the walkvae modules it imports (imports inside functions
    included; a package's own ``__init__`` left out of its modules' edges)."""
    graph = {}
    for path in sorted((src / PACKAGE).rglob("*.py")):
        name = module_name(src, path)
        imported = imported_modules(ast.parse(path.read_text(), str(path)), src, name)
        graph[name] = {m for m in imported if m != name and not name.startswith(m + ".")}
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The groups of modules that import each other, directly or round a loop (the strongly connected
    components of more than one module, each sorted), iteratively (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, edges = work[-1]
            child = next(edges, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                group = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    group.append(member)
                    if member == node:
                        break
                if len(group) > 1:
                    cycles.append(sorted(group))
    return cycles


def stage_scripts(dvc_yaml: dict) -> dict[str, str]:
    """Stage name -> the ``pipelines/*.py`` script its ``cmd`` runs."""
    out = {}
    for name, stage in (dvc_yaml.get("stages") or {}).items():
        match = SCRIPT.search(str(stage.get("cmd", "")))
        if match:
            out[name] = match.group(1)
    return out


def generated_deps(root: Path, dvc_yaml: dict) -> dict[str, list[str]]:
    """Stage -> its code deps (root-relative, the script first)."""
    out = {}
    for stage, script in stage_scripts(dvc_yaml).items():
        files = import_closure(root / script, root).files
        rel = sorted(f.relative_to(root).as_posix() for f in files)
        out[stage] = [script] + [r for r in rel if r != script]
    return out


def is_code_dep(dep: str) -> bool:
    return dep.startswith(CODE_PREFIXES)


def differences(root: Path, dvc_yaml: dict) -> dict[str, dict[str, list[str]]]:
    """Per stage whose listed code deps differ from the generated ones: ``missing`` and ``extra``."""
    out = {}
    for stage, want in generated_deps(root, dvc_yaml).items():
        listed = {d for d in dvc_yaml["stages"][stage].get("deps") or [] if isinstance(d, str) and is_code_dep(d)}
        missing, extra = sorted(set(want) - listed), sorted(listed - set(want))
        if missing or extra:
            out[stage] = {"missing": missing, "extra": extra}
    return out


def rewrite(text: str, deps: dict[str, list[str]]) -> str:
    """``dvc.yaml`` text with each stage's code deps replaced by ``deps[stage]`` (the other deps, the
    comments and everything outside ``deps:`` kept as they are)."""
    lines = text.splitlines(keepends=True)
    out: list[str] = []
    stage = None
    i = 0
    while i < len(lines):
        line = lines[i]
        head = re.match(r"^  (\w[\w-]*):\s*$", line)
        if head:
            stage = head.group(1)
        block = re.match(r"^(\s+)deps:\s*$", line)
        if not (block and stage in deps):
            out.append(line)
            i += 1
            continue
        out.append(line)
        i += 1
        item_indent = None
        kept = []
        while i < len(lines):
            item = re.match(r"^(\s+)- (.*?)\s*$", lines[i])
            if not item or len(item.group(1)) <= len(block.group(1)):
                break
            item_indent = item.group(1)
            if not is_code_dep(item.group(2)):
                kept.append(lines[i])
            i += 1
        indent = item_indent or block.group(1) + "  "
        out += [f"{indent}- {d}\n" for d in deps[stage]] + kept
    return "".join(out)


def main(argv: list[str] | None = None) -> int:
    import yaml

    from walkvae.config import PROJECT_ROOT

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="fail when dvc.yaml's code deps are stale")
    mode.add_argument("--write", action="store_true", help="rewrite the code deps in dvc.yaml")
    parser.add_argument("--root", type=Path, default=PROJECT_ROOT)
    args = parser.parse_args(argv)
    path = args.root / "dvc.yaml"
    text = path.read_text()
    spec = yaml.safe_load(text)
    if args.write:
        new = rewrite(text, generated_deps(args.root, spec))
        if new != text:
            path.write_text(new)
        return 0
    diff = differences(args.root, spec)
    for stage, d in diff.items():
        for dep in d["missing"]:
            print(f"dvc.yaml: stage {stage} runs {dep} but does not depend on it", file=sys.stderr)
        for dep in d["extra"]:
            print(f"dvc.yaml: stage {stage} depends on {dep}, which it does not run", file=sys.stderr)
    if diff:
        print("run `python -m walkvae.dvcgraph --write` to regenerate the code deps", file=sys.stderr)
    return 1 if diff else 0


if __name__ == "__main__":
    sys.exit(main())

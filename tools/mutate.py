"""`./dev mutate`: plant small plausible bugs (mutants) in the mathematics, one at a time, and see whether the tests
catch them. Not part of CI.

Each mutant changes one operator or constant of one module (`a + b` -> `a - b`, `<` -> `<=`, `and` -> `or`,
`not x` -> `x`, `1` -> `2`, `True` -> `False`, `@` -> `*` is left out as it seldom type-checks, ...). The
mutated module is written into a scratch copy of the repository, whose package is put first on the import
path, and the module's tests are run there (tests/<layer>/test_<module>*.py, or the layer's tests when no file
matches); a mutant is *caught* when they fail or time out. The report (mutants.json and mutants.md in --out)
gives the share caught per folder and lists the survivors with their line, to be killed by a test or
explained (an equivalent mutant: one that cannot change any result).

mutmut and cosmic-ray import the mutated code by its file path; this project installs its folders under the
`legvision` namespace (package-dir), which they do not follow, hence this small runner.
"""
from __future__ import annotations

import argparse
import ast
import json
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("models", "systems", "diagrams", "analysis", "cli")
DEFAULT_TARGETS = ("models", "systems", "analysis/calibration", "analysis/stability.py", "analysis/singularity.py",
                   "analysis/linearization.py")

BINOP_SWAPS = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult, ast.Pow: ast.Mult,
               ast.FloorDiv: ast.Div, ast.Mod: ast.FloorDiv}
CMP_SWAPS = {ast.Lt: ast.LtE, ast.LtE: ast.Lt, ast.Gt: ast.GtE, ast.GtE: ast.Gt, ast.Eq: ast.NotEq,
             ast.NotEq: ast.Eq, ast.Is: ast.IsNot, ast.IsNot: ast.Is, ast.In: ast.NotIn, ast.NotIn: ast.In}


@dataclass
class Mutant:
    module: str  # path relative to the repository
    line: int
    description: str
    index: int  # which candidate site in the module
    status: str = "pending"  # caught, survived, timeout, error (the mutated module does not import: caught)
    seconds: float = 0.0


class _Sites(ast.NodeVisitor):
    """Every mutable site of a module, in visiting order: (node, description)."""

    def __init__(self):
        self.sites: list[tuple[ast.AST, str]] = []
        self._in_docstring_or_annotation = False

    def visit_BinOp(self, node):
        if type(node.op) in BINOP_SWAPS:
            self.sites.append((node, f"{type(node.op).__name__} -> {BINOP_SWAPS[type(node.op)].__name__}"))
        self.generic_visit(node)

    def visit_Compare(self, node):
        if len(node.ops) == 1 and type(node.ops[0]) in CMP_SWAPS:
            self.sites.append((node, f"{type(node.ops[0]).__name__} -> {CMP_SWAPS[type(node.ops[0])].__name__}"))
        self.generic_visit(node)

    def visit_BoolOp(self, node):
        self.sites.append((node, "And -> Or" if isinstance(node.op, ast.And) else "Or -> And"))
        self.generic_visit(node)

    def visit_UnaryOp(self, node):
        if isinstance(node.op, (ast.Not, ast.USub)):
            self.sites.append((node, f"drop {type(node.op).__name__}"))
        self.generic_visit(node)

    def visit_Constant(self, node):
        if isinstance(node.value, bool):
            self.sites.append((node, f"{node.value} -> {not node.value}"))
        elif isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            self.sites.append((node, f"{node.value!r} -> {_bumped(node.value)!r}"))

    # Docstrings, type annotations and decorators hold no behaviour worth mutating.
    def visit_Expr(self, node):
        if not (isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)):
            self.generic_visit(node)

    def visit_AnnAssign(self, node):
        if node.value is not None:
            self.visit(node.value)

    def visit_arg(self, node):
        return

    def visit_keyword(self, node):
        # axis=-1 vs axis=1 and the like are equivalent on the arrays this code uses; dtype/keepdims are not maths.
        if node.arg not in ("axis", "axes", "keepdims", "dtype", "indent", "dpi", "figsize"):
            self.visit(node.value)

    def visit_FunctionDef(self, node):
        for part in (*node.args.defaults, *node.args.kw_defaults):
            if part is not None:
                self.visit(part)
        for stmt in node.body:
            self.visit(stmt)

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_ClassDef(self, node):
        for stmt in node.body:
            self.visit(stmt)


def _bumped(value):
    if isinstance(value, int):
        return value + 1
    return value * 2.0 if value != 0 else 1.0


def _apply(tree: ast.Module, index: int) -> ast.Module:
    """A copy of `tree` with its index-th site mutated."""
    import copy

    tree = copy.deepcopy(tree)
    visitor = _Sites()
    visitor.visit(tree)
    node, _ = visitor.sites[index]
    if isinstance(node, ast.BinOp):
        node.op = BINOP_SWAPS[type(node.op)]()
    elif isinstance(node, ast.Compare):
        node.ops = [CMP_SWAPS[type(node.ops[0])]()]
    elif isinstance(node, ast.BoolOp):
        node.op = ast.Or() if isinstance(node.op, ast.And) else ast.And()
    elif isinstance(node, ast.UnaryOp):
        replacement = node.operand
        _replace_node(tree, node, replacement)
    elif isinstance(node, ast.Constant):
        node.value = (not node.value) if isinstance(node.value, bool) else _bumped(node.value)
    return ast.fix_missing_locations(tree)


def _replace_node(tree, old, new):
    for parent in ast.walk(tree):
        for name, value in ast.iter_fields(parent):
            if value is old:
                setattr(parent, name, new)
                return
            if isinstance(value, list):
                for k, item in enumerate(value):
                    if item is old:
                        value[k] = new
                        return


def module_sites(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text())
    visitor = _Sites()
    visitor.visit(tree)
    return [(getattr(node, "lineno", 0), description) for node, description in visitor.sites]


def tests_for(module: Path) -> list[str]:
    """tests/<layer>/test_<stem>*.py (for a package module, also test_<package>*.py); else the layer's tests."""
    rel = module.relative_to(ROOT)
    layer = rel.parts[0]
    stems = {module.stem} | ({rel.parts[-2]} if len(rel.parts) > 2 else set())
    found = sorted({str(p.relative_to(ROOT)) for s in stems for p in (ROOT / "tests" / layer).glob(f"test_{s}*.py")})
    return found or [f"tests/{layer}"]


def _scratch_copy(destination: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for name in files:
        source = ROOT / name
        if source.is_file():
            target = destination / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target)
    package = destination / "_import_path" / "legvision"
    package.mkdir(parents=True)
    (package / "__init__.py").write_text("")
    for layer in LAYERS:
        (package / layer).symlink_to(destination / layer, target_is_directory=True)


def _run_tests(scratch: Path, tests: list[str], timeout: float, report_failure: bool = False) -> tuple[str, float]:
    env = {**os.environ, "PYTHONPATH": str(scratch / "_import_path"), "MPLBACKEND": "Agg"}
    start = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests], cwd=scratch,
                              env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - start
    if report_failure and proc.returncode != 0:
        print("\n".join(proc.stdout.splitlines()[-15:]), file=sys.stderr)
    return ("survived" if proc.returncode == 0 else "caught"), time.perf_counter() - start


def _targets(names) -> list[Path]:
    modules = []
    for name in names:
        path = ROOT / name
        if path.is_dir():
            modules += sorted(p for p in path.rglob("*.py") if p.name != "__init__.py")
        elif path.is_file():
            modules.append(path)
        else:
            raise SystemExit(f"mutate: error: {name}: no such module or folder")
    return modules


def _folder(module: str) -> str:
    parts = Path(module).parts
    return "/".join(parts[:2]) if parts[0] == "analysis" and len(parts) > 2 else parts[0]


def _percent(score) -> str:
    return "-" if score is None else f"{100 * score:.0f} %"


def report(mutants: list[Mutant]) -> tuple[dict, str]:
    folders: dict[str, dict[str, int]] = {}
    for m in mutants:
        f = folders.setdefault(_folder(m.module), {"mutants": 0, "caught": 0})
        if m.status != "pending":
            f["mutants"] += 1
            f["caught"] += m.status in ("caught", "timeout")
    total = {"mutants": sum(f["mutants"] for f in folders.values()), "caught": sum(f["caught"] for f in folders.values())}
    for f in (*folders.values(), total):
        f["score"] = f["caught"] / f["mutants"] if f["mutants"] else None
    survivors = [asdict(m) for m in mutants if m.status == "survived"]
    lines = ["# Mutation testing (`./dev mutate`)", "", "| folder | mutants | caught | score |", "| --- | --- | --- | --- |"]
    for name, f in sorted(folders.items()):
        lines.append(f"| {name} | {f['mutants']} | {f['caught']} | {_percent(f['score'])} |")
    lines.append(f"| **all** | {total['mutants']} | {total['caught']} | {_percent(total['score'])} |")
    lines += ["", "## Survivors", ""] + [f"- `{s['module']}:{s['line']}` {s['description']}" for s in survivors]
    return {"folders": folders, "total": total, "survivors": survivors, "mutants": [asdict(m) for m in mutants]}, \
        "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="./dev mutate", description=__doc__.split("\n\n")[0])
    p.add_argument("targets", nargs="*", default=list(DEFAULT_TARGETS), help=f"modules or folders (default: {' '.join(DEFAULT_TARGETS)})")
    p.add_argument("--sample", type=int, default=0, metavar="N", help="at most N mutants per module, drawn at random (default: all)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    p.add_argument("--timeout-factor", type=float, default=3.0, help="a mutant's tests time out at this multiple of the clean run")
    p.add_argument("--out", default="results/mutate", help="report folder (default results/mutate)")
    p.add_argument("--list", action="store_true", help="only list the mutants")
    args = p.parse_args(argv)
    rng = random.Random(args.seed)
    mutants: list[Mutant] = []
    for module in _targets(args.targets):
        sites = module_sites(module)
        chosen = list(range(len(sites)))
        if args.sample and len(chosen) > args.sample:
            chosen = sorted(rng.sample(chosen, args.sample))
        mutants += [Mutant(str(module.relative_to(ROOT)), sites[k][0], sites[k][1], k) for k in chosen]
    if args.list:
        for m in mutants:
            print(f"{m.module}:{m.line} {m.description}")
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="legvision-mutate-") as tmp:
        scratch = Path(tmp)
        _scratch_copy(scratch)
        baseline: dict[str, float] = {}
        for k, m in enumerate(mutants):
            module = ROOT / m.module
            tests = tests_for(module)
            key = " ".join(tests)
            if key not in baseline:
                status, seconds = _run_tests(scratch, tests, timeout=3600, report_failure=True)
                if status != "survived":
                    print(f"mutate: the clean tests fail for {m.module} ({key}); skipping its mutants", file=sys.stderr)
                    baseline[key] = -1.0
                else:
                    baseline[key] = seconds
            if baseline[key] < 0:
                m.status = "pending"
                continue
            source = module.read_text()
            mutated = ast.unparse(_apply(ast.parse(source), m.index))
            target = scratch / m.module
            try:
                target.write_text(mutated)
                m.status, m.seconds = _run_tests(scratch, tests, timeout=max(30.0, args.timeout_factor * baseline[key]))
            finally:
                target.write_text(source)
            print(f"[{k + 1}/{len(mutants)}] {m.status:8s} {m.module}:{m.line} {m.description}", file=sys.stderr, flush=True)
            data, text = report(mutants)
            (out / "mutants.json").write_text(json.dumps(data, indent=1))
            (out / "mutants.md").write_text(text)
    data, text = report(mutants)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

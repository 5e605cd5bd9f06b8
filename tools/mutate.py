"""`./dev mutate`: plant small plausible bugs (mutants) in the mathematics, one at a time, and see whether the tests
catch them. Not part of CI; docs/testing.md.

Each mutant changes one operator or constant of one module (`a + b` -> `a - b`, `<` -> `<=`, `and` -> `or`,
`not x` -> `x`, `1` -> `2`, `True` -> `False`, `@` -> `*` is left out as it seldom type-checks, ...). The
mutated module is written into a scratch copy of the repository, whose package is put first on the import
path, and the tests that can see the module are run there (`tests_for`: the module's own test files, then every
test file that imports it, directly or through a test helper, found by grep), with -x and a timeout per
mutant; a mutant is *caught* when they fail or time out. A survivor that cannot change any result is an
*equivalent* mutant: listed, with the reason, in tools/mutate_equivalent.txt, it counts as explained. The report
(mutants.json and mutants.md in --out) gives the share caught per folder, equivalent mutants left out of the
denominator, and lists the survivors with their line and source, to be killed by a test or explained.

mutmut and cosmic-ray import the mutated code by its file path; this project installs its folders under the
`legvision` namespace (package-dir), which they do not follow, hence this small runner.
"""
from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import random
import re
import shutil
import signal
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
EQUIVALENT_FILE = ROOT / "tools" / "mutate_equivalent.txt"
# Left out of every mutant's tests: the CLI's process-level robustness (signals, kills, Dask, resource limits: exit
# codes and files kept, not the mathematics), 430 of the suite's 772 s (pytest --junitxml, loaded machine).
LEFT_OUT = ("tests/cli/test_robustness*.py",)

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
    status: str = "pending"  # caught, survived, timeout, equivalent (a survivor listed in EQUIVALENT_FILE)
    seconds: float = 0.0
    source: str = ""  # the mutated line, stripped (what EQUIVALENT_FILE matches, line numbers move)
    tests: int = 0  # how many test files were run
    module_sha: str = ""  # of the module's source
    caught_by: str = ""  # the test that failed (path::name), and the sha of its file
    caught_by_sha: str = ""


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


def module_sites(path: Path) -> list[tuple[int, str, str]]:
    """(line, description, stripped source line) of every site."""
    text = path.read_text()
    lines = text.splitlines()
    visitor = _Sites()
    visitor.visit(ast.parse(text))
    sites = []
    for node, description in visitor.sites:
        line = getattr(node, "lineno", 0)
        sites.append((line, description, lines[line - 1].strip() if 0 < line <= len(lines) else ""))
    return sites


def _dotted(module: Path, root: Path) -> str:
    return "legvision." + ".".join(module.relative_to(root).with_suffix("").parts)


def _imports(text: str, dotted: str) -> bool:
    """Whether source `text` imports `dotted` (legvision.a.b): `legvision.a.b` anywhere, or `from legvision.a import (.., b`."""
    if re.search(re.escape(dotted) + r"(?![\w])", text):
        return True
    parent, _, name = dotted.rpartition(".")
    pattern = r"from\s+" + re.escape(parent) + r"\s+import\s+(\([^)]*|[^\n]*)\b" + re.escape(name) + r"\b"
    return re.search(pattern, text) is not None


def _importers(texts: dict[Path, str], names: list[str], root: Path) -> list[Path]:
    """The test files (tests/<layer>/test_*.py) whose source imports one of `names`, directly or through a test helper."""
    helpers = [p for p, text in texts.items() if not p.name.startswith("test_") and p.name != "__init__.py"
               and any(_imports(text, n) for n in names)]
    names = names + [".".join(h.relative_to(root).with_suffix("").parts) for h in helpers]
    return [p for p, text in texts.items() if p.name.startswith("test_") and any(_imports(text, n) for n in names)]


def tests_for(module: Path, root: Path = ROOT) -> list[str]:
    """The test files that can see `module`, the quickest to fail first: tests/<layer>/test_<stem>*.py (for a package
    module also test_<package>*.py), then every test file importing the module (or its package, which re-exports it),
    directly or through a test helper, lower layers first. A module no test imports (a LeafSystem only diagrams
    build) gets the tests of the library modules importing it. tests/test_*.py (layers, packaging, examples) check the
    repository's structure, not the mathematics, and are left out, as are LEFT_OUT."""
    rel = module.relative_to(root)
    layer = rel.parts[0]
    stems = {module.stem} | ({rel.parts[-2]} if len(rel.parts) > 2 else set())
    own = sorted({str(p.relative_to(root)) for s in stems for p in (root / "tests" / layer).glob(f"test_{s}*.py")})
    names = [_dotted(module, root)] + ([_dotted(module.parent, root)] if len(rel.parts) > 2 else [])
    left_out = {p for pattern in LEFT_OUT for p in root.glob(pattern)}
    texts = {p: p.read_text() for p in (root / "tests").glob("*/*.py") if p not in left_out}
    importers = _importers(texts, names, root)
    if not own and not importers:
        users = [p for folder in LAYERS for p in (root / folder).rglob("*.py")
                 if p != module and p.name != "__init__.py" and any(_imports(p.read_text(), n) for n in names)]
        importers = _importers(texts, [_dotted(u, root) for u in users], root)
    order = {name: k for k, name in enumerate(LAYERS)}
    importers.sort(key=lambda p: (order[p.relative_to(root).parts[1]], str(p)))
    found = own + [str(p.relative_to(root)) for p in importers if str(p.relative_to(root)) not in own]
    return found or [f"tests/{layer}"]


def _sha(path: Path) -> str:
    return hashlib.sha1(path.read_bytes()).hexdigest() if path.is_file() else ""


def _reusable(previous: dict | None, m: Mutant, root: Path) -> bool:
    """Whether a previous run's verdict `caught` still holds: same module source, same site, and the test that failed
    then is in an unchanged file (the tests are deterministic: every generator is seeded)."""
    if not previous or previous.get("status") not in ("caught", "timeout") or not previous.get("caught_by"):
        return False
    same_site = all(previous.get(k) == getattr(m, k) for k in ("module", "index", "description", "module_sha"))
    test_file = previous["caught_by"].split("::")[0]
    return same_site and _sha(root / test_file) == previous.get("caught_by_sha")


def load_equivalent(path: Path = EQUIVALENT_FILE) -> dict[tuple[str, str, str], str]:
    """(module, stripped source line, description) -> reason, from lines `module | source | description | reason`."""
    entries = {}
    if path.is_file():
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            parts = [part.strip() for part in line.split(" | ")]
            if len(parts) != 4 or not parts[3]:
                raise SystemExit(f"mutate: error: {path.name}:{number}: expected 'module | source | description | reason'")
            entries[tuple(parts[:3])] = parts[3]
    return entries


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


def _run_tests(scratch: Path, tests: list[str], timeout: float) -> tuple[str, float, list[str], str]:
    """(survived | caught | timeout, seconds, the failed test ids, the output's tail)."""
    env = {**os.environ, "PYTHONPATH": str(scratch / "_import_path"), "MPLBACKEND": "Agg"}
    start = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-rfE", "-p", "no:cacheprovider", *tests],
                              check=False, cwd=scratch, env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", time.perf_counter() - start, [], ""
    seconds = time.perf_counter() - start
    if proc.returncode == 0:
        return "survived", seconds, [], ""
    failed = [line.split(" ", 1)[1].split(" - ")[0].strip() for line in proc.stdout.splitlines()
              if line.startswith(("FAILED ", "ERROR ")) and " " in line]
    return "caught", seconds, failed, "\n".join(proc.stdout.splitlines()[-15:])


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


def report(mutants: list[Mutant], equivalent: dict | None = None) -> tuple[dict, str]:
    """Per folder: mutants run, caught (failed or timed out), equivalent (explained), survived; score =
    caught / (mutants - equivalent)."""
    equivalent = equivalent or {}
    folders: dict[str, dict[str, int]] = {}
    for m in mutants:
        f = folders.setdefault(_folder(m.module), {"mutants": 0, "caught": 0, "equivalent": 0, "survived": 0})
        if m.status != "pending":
            f["mutants"] += 1
            f["caught"] += m.status in ("caught", "timeout")
            f["equivalent"] += m.status == "equivalent"
            f["survived"] += m.status == "survived"
    total = {key: sum(f[key] for f in folders.values()) for key in ("mutants", "caught", "equivalent", "survived")}
    for f in (*folders.values(), total):
        scored = f["mutants"] - f["equivalent"]
        f["score"] = f["caught"] / scored if scored else None
    survivors = [asdict(m) for m in mutants if m.status == "survived"]
    explained = [asdict(m) for m in mutants if m.status == "equivalent"]
    lines = ["# Mutation testing (`./dev mutate`)", "", "Score: caught / (mutants - equivalent).", "",
             "| folder | mutants | caught | equivalent | survived | score |", "| --- | --- | --- | --- | --- | --- |"]
    for name, f in sorted(folders.items()):
        lines.append(f"| {name} | {f['mutants']} | {f['caught']} | {f['equivalent']} | {f['survived']} | "
                     f"{_percent(f['score'])} |")
    lines.append(f"| **all** | {total['mutants']} | {total['caught']} | {total['equivalent']} | {total['survived']} | "
                 f"{_percent(total['score'])} |")
    lines += ["", "## Survivors", ""] + [f"- `{s['module']}:{s['line']}` {s['description']}: `{s['source']}`"
                                         for s in survivors]
    lines += ["", "## Equivalent (tools/mutate_equivalent.txt)", ""]
    lines += [f"- `{e['module']}:{e['line']}` {e['description']}: "
              f"{equivalent.get((e['module'], e['source'], e['description']), '')}" for e in explained]
    return {"folders": folders, "total": total, "survivors": survivors, "mutants": [asdict(m) for m in mutants]}, \
        "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="./dev mutate", description=__doc__.split("\n\n")[0])
    p.add_argument("targets", nargs="*", default=list(DEFAULT_TARGETS), help=f"modules or folders (default: {' '.join(DEFAULT_TARGETS)})")
    p.add_argument("--sample", type=int, default=0, metavar="N",
                   help="at most N mutants per module, drawn at random, the same for a module whatever the others (default: all)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sample (default 0)")
    p.add_argument("--timeout-factor", type=float, default=3.0,
                   help="a mutant's tests time out at this multiple of their longest passing run (at least 30 s)")
    p.add_argument("--max-seconds", type=float, default=1800.0,
                   help="the timeout of a test list not yet seen passing (default 1800)")
    p.add_argument("--check-equivalent", action="store_true",
                   help="also run the mutants listed as equivalent (by default they are not run and count as explained)")
    p.add_argument("--out", default="results/mutate", help="report folder (default results/mutate)")
    p.add_argument("--list", action="store_true", help="only list the mutants and the test files each would run")
    p.add_argument("--resume", metavar="JSON", help="an interrupted run's mutants.json, same tree: keep its verdicts")
    p.add_argument("--reuse", metavar="JSON", help="a previous run's mutants.json: a mutant caught there by a test whose "
                   "file and whose module are unchanged is not run again")
    p.add_argument("--tests", nargs="+", metavar="TEST", help="run these tests instead of tests_for's (while writing a "
                   "test: which mutants of one module does it catch?)")
    args = p.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # kill: still remove the scratch copy
    equivalent = load_equivalent()
    mutants: list[Mutant] = []
    for module in _targets(args.targets):
        sites = module_sites(module)
        chosen = list(range(len(sites)))
        rel = str(module.relative_to(ROOT))
        if args.sample and len(chosen) > args.sample:
            chosen = sorted(random.Random(f"{args.seed}:{rel}").sample(chosen, args.sample))
        sha = _sha(module)
        mutants += [Mutant(rel, sites[k][0], sites[k][1], k, source=sites[k][2], module_sha=sha) for k in chosen]
    targeted = {m.module for m in mutants}
    for module, source, description in equivalent:
        if module in targeted and not any((src, d) == (source, description) for _, d, src in module_sites(ROOT / module)):
            print(f"mutate: {EQUIVALENT_FILE.name}: no site '{module} | {source} | {description}' any more (stale)",
                  file=sys.stderr)
    done = {}
    if args.resume:
        done = {(d["module"], d["index"], d["description"], d["module_sha"]): d
                for d in json.loads(Path(args.resume).read_text())["mutants"] if d["status"] != "pending"}
    previous = {}
    if args.reuse:
        previous = {(d["module"], d["index"], d["description"]): d
                    for d in json.loads(Path(args.reuse).read_text())["mutants"]}
    if args.list:
        for m in mutants:
            print(f"{m.module}:{m.line} {m.description}: {m.source}  [{len(tests_for(ROOT / m.module))} test files]")
        return 0
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="legvision-mutate-") as tmp:
        scratch = Path(tmp)
        _scratch_copy(scratch)
        # A clean run of a mutant's whole test list is only needed to set its timeout: a survivor's run is one (the
        # mutant changed nothing those tests see). A caught mutant is confirmed by running the test that failed on
        # the clean code: it must pass there.
        clean_seconds: dict[str, float] = {}
        clean_ok: dict[str, bool] = {}
        for k, m in enumerate(mutants):
            key3 = (m.module, m.source, m.description)
            if key3 in equivalent and not args.check_equivalent:
                m.status = "equivalent"
                print(f"[{k + 1}/{len(mutants)}] {m.status:10s} {m.module}:{m.line} {m.description}", file=sys.stderr)
                continue
            kept = done.get((m.module, m.index, m.description, m.module_sha))
            if kept:
                for name in ("status", "seconds", "tests", "caught_by", "caught_by_sha"):
                    setattr(m, name, kept[name])
                print(f"[{k + 1}/{len(mutants)}] {m.status:10s} {m.module}:{m.line} {m.description} (resumed)", file=sys.stderr)
                continue
            old = previous.get((m.module, m.index, m.description))
            if _reusable(old, m, scratch):
                m.status, m.seconds, m.tests = old["status"], 0.0, old["tests"]
                m.caught_by, m.caught_by_sha = old["caught_by"], old["caught_by_sha"]
                print(f"[{k + 1}/{len(mutants)}] {m.status:10s} {m.module}:{m.line} {m.description} (reused: "
                      f"{m.caught_by})", file=sys.stderr, flush=True)
                continue
            tests = args.tests or tests_for(scratch / m.module, scratch)  # the tests as they were when the run started
            m.tests = len(tests)
            # Two stages: the tests of the module's own layer first (they catch most mutants, and a smaller pytest
            # collects faster), then the others, only if the first stage passed.
            layer = f"tests/{Path(m.module).parts[0]}/"
            stages = [part for part in ([t for t in tests if t.startswith(layer)], [t for t in tests if not t.startswith(layer)])
                      if part]
            target = scratch / m.module
            source = target.read_text()
            m.seconds, failed, tail = 0.0, [], ""
            try:
                target.write_text(ast.unparse(_apply(ast.parse(source), m.index)))
                for stage in stages:
                    key = " ".join(stage)
                    timeout = max(30.0, args.timeout_factor * clean_seconds[key]) if key in clean_seconds else args.max_seconds
                    m.status, seconds, failed, tail = _run_tests(scratch, stage, timeout)
                    m.seconds += seconds
                    if m.status != "survived":
                        break
                    clean_seconds[key] = max(clean_seconds.get(key, 0.0), seconds)
            finally:
                target.write_text(source)
            if m.status == "survived":
                if key3 in equivalent:
                    m.status = "equivalent"
            elif m.status == "caught":
                checks = failed[:1] or stage  # no test id (a collection error): the whole stage, clean
                check = " ".join(checks)
                if check not in clean_ok:
                    clean_ok[check] = _run_tests(scratch, checks, args.max_seconds)[0] == "survived"
                if not clean_ok[check]:
                    print(f"mutate: {check} fails on the clean code too; {m.module}:{m.line} left pending\n{tail}",
                          file=sys.stderr)
                    m.status = "pending"
                elif failed:
                    m.caught_by, m.caught_by_sha = failed[0], _sha(scratch / failed[0].split("::")[0])
            print(f"[{k + 1}/{len(mutants)}] {m.status:10s} {m.module}:{m.line} {m.description} "
                  f"({m.seconds:.0f} s, {m.tests} test files)", file=sys.stderr, flush=True)
            data, text = report(mutants, equivalent)
            (out / "mutants.json").write_text(json.dumps(data, indent=1))
            (out / "mutants.md").write_text(text)
    data, text = report(mutants, equivalent)
    (out / "mutants.json").write_text(json.dumps(data, indent=1))
    (out / "mutants.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())

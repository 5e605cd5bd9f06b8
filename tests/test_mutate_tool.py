"""tools/mutate.py (`./dev mutate`): each mutant changes one site, the test mapping finds the importers, the
equivalent list is read strictly."""
import ast
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def mutate():
    spec = importlib.util.spec_from_file_location("mutate_tool", ROOT / "tools" / "mutate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["mutate_tool"] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules["mutate_tool"]


def test_each_mutant_changes_one_site(mutate):
    source = "def f(a, b=2):\n    '''doc 1'''\n    return a + b if not a < 3 else -a\n"
    tree = ast.parse(source)
    visitor = mutate._Sites()
    visitor.visit(tree)
    descriptions = [d for _, d in visitor.sites]
    assert sorted(descriptions) == sorted(["2 -> 3", "Add -> Sub", "drop Not", "Lt -> LtE", "3 -> 4", "drop USub"])
    original = ast.unparse(tree)
    mutants = {ast.unparse(mutate._apply(tree, k)) for k in range(len(descriptions))}
    assert len(mutants) == len(descriptions) and original not in mutants  # six different programs
    namespace = {}
    exec(ast.unparse(mutate._apply(tree, descriptions.index("Add -> Sub"))), namespace)  # noqa: S102 (our own snippet)
    assert namespace["f"](5) == 3  # 5 - 2
    assert ast.unparse(tree) == ast.unparse(ast.parse(source))  # the original tree is not touched


def test_the_tests_of_a_module_are_its_own_then_its_importers(mutate):
    tests = mutate.tests_for(ROOT / "models" / "gain.py")
    assert tests[0] == "tests/models/test_gain.py"
    assert "tests/systems/test_leg_servo_controller.py" in tests  # imports legvision.models.gain
    assert not any(t.startswith("tests/cli/test_robustness") for t in mutate.tests_for(ROOT / "models" / "errors.py"))


def test_equivalent_entries_need_four_fields(mutate, tmp_path):
    good = tmp_path / "eq.txt"
    good.write_text("# comment\n\nmodels/a.py | x = 1 | 1 -> 2 | a reason\n")
    assert mutate.load_equivalent(good) == {("models/a.py", "x = 1", "1 -> 2"): "a reason"}
    bad = tmp_path / "bad.txt"
    bad.write_text("models/a.py | x = 1 | 1 -> 2\n")
    with pytest.raises(SystemExit, match="bad.txt:1"):
        mutate.load_equivalent(bad)
    for (module, source, description) in mutate.load_equivalent():  # the project's list names real sites
        assert any((s, d) == (source, description) for _, d, s in mutate.module_sites(ROOT / module)), module

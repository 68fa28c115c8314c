"""The test markers are right: every test that reaches Blender carries ``blender``, so `make test-fast`
(``-m "not blender and not cycles and not ray and not slow"``) never starts it.

A static check over the test files (no test is run): a test reaches Blender when its body, a helper
or fixture of its module, a fixture of a conftest.py above it or a function of a shared helper module
(tests/fixtures/boxroom.py, ...) imports bpy (also in a script it hands to a bpy process), calls a
launcher of Blender work (``BLENDER_CALLS``), runs pipeline steps that build or render (``run_scene``
without a literal list of ``SAFE_STEPS``), or runs ``lenscope scene`` / ``farm`` / ``verify`` past
those steps. Such a test is marked by its module's ``pytestmark``,
its own decorators or its class's; a fixture whose Blender branch is a ``pytest.param`` marked
``blender`` gates that branch itself.
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

TESTS = Path(__file__).resolve().parent

#: functions of the project that start a Blender process (directly or through the pipeline)
BLENDER_CALLS = frozenset({
    "run_worker",  # blender_jobs.run_worker: the one launcher of Blender jobs
    "bpy_command", "blender_version",  # a bpy process of their own
    "make_scene", "run_farm", "verify_scene",  # every step, the farm, a regenerated scene
    "render_cells", "make_preview", "make_pose",  # the world gallery, asset previews, the labels picture
})
#: pipeline steps that never start Blender (blend, render, preview and manifest do)
SAFE_STEPS = frozenset({"spec", "mesh", "poses", "views", "plan", "groundtruth", "contact", "covisibility",
                        "shard"})
#: `lenscope` commands that reach Blender unless ``--steps`` keeps to SAFE_STEPS
CLI_COMMANDS = frozenset({"scene", "farm", "verify"})
#: tests the check would flag that never start Blender: "file::test" -> why
NOT_BLENDER = {
    "test_import_rules.py::test_rule_checker_sees_a_violation": "writes 'import bpy' into a file it parses",
}


def _parse(path: Path) -> ast.Module:
    return _parse_text(path.read_text())


@functools.cache
def _parse_text(text: str) -> ast.Module:
    return ast.parse(text)


def _may_reach(text: str, bpy_scripts: set[str]) -> bool:
    """A cheap first look: ``text`` holds a word that every way of reaching Blender needs."""
    words = ("bpy", "lenscope.generator.blender", "run_scene", *BLENDER_CALLS, *bpy_scripts,
             *(q + c + q for c in CLI_COMMANDS for q in "'\""))
    return any(w in text for w in words)


def _is_mark(node: ast.AST, name: str) -> bool:
    """``node`` contains ``pytest.mark.<name>`` (also called, or inside a list of marks)."""
    return any(isinstance(n, ast.Attribute) and n.attr == name and isinstance(n.value, ast.Attribute)
               and n.value.attr == "mark" for n in ast.walk(node))


def _literal_steps(node: ast.AST | None, consts: dict[str, ast.AST]) -> set[str] | None:
    """The step names of a literal list/tuple (a module-level name, a slice or a comma string), else None."""
    if isinstance(node, ast.Subscript):
        node = node.value
    if isinstance(node, ast.Name):
        node = consts.get(node.id)
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return set(node.value.split(","))
    if isinstance(node, (ast.List, ast.Tuple)) and all(isinstance(e, ast.Constant) for e in node.elts):
        return {e.value for e in node.elts}
    return None


def _cli_reaches_blender(words: list[ast.AST], consts: dict[str, ast.AST]) -> bool:
    """A `lenscope` command line (``["scene", ...]``, ``[python, "-m", "lenscope", "farm", ...]``)."""
    values = [w.value if isinstance(w, ast.Constant) else None for w in words]
    if "lenscope" in values:
        values = values[values.index("lenscope") + 1:]
        words = words[len(words) - len(values):]
    if not values or values[0] not in CLI_COMMANDS:
        return False
    if values[0] == "scene" and "--steps" in values:
        steps = _literal_steps(words[values.index("--steps") + 1], consts)
        return steps is None or not steps <= SAFE_STEPS
    return True


def _direct(node: ast.AST, consts: dict[str, ast.AST], bpy_scripts: set[str]) -> str | None:
    """Why the code under ``node`` itself reaches Blender, else None."""
    for n in ast.walk(node):
        if isinstance(n, ast.Import) and any(a.name.split(".")[0] == "bpy" for a in n.names):
            return "imports bpy"
        if isinstance(n, ast.ImportFrom) and (n.module or "").split(".")[0] == "bpy":
            return "imports bpy"
        if isinstance(n, ast.Constant) and isinstance(n.value, str):
            if "import bpy" in n.value or "lenscope.generator.blender" in n.value:
                return "runs a bpy script"
            if n.value in bpy_scripts:
                return f"runs {n.value}"
        if isinstance(n, (ast.Name, ast.Attribute)):
            name = n.id if isinstance(n, ast.Name) else n.attr
            if name in BLENDER_CALLS:
                return f"calls {name}"
        if isinstance(n, ast.Call):
            fn = n.func.id if isinstance(n.func, ast.Name) else getattr(n.func, "attr", None)
            if fn == "run_scene":
                steps = n.args[1] if len(n.args) > 1 else next((k.value for k in n.keywords if k.arg == "steps"), None)
                got = _literal_steps(steps, consts)
                if got is None or not got <= SAFE_STEPS:
                    return "runs pipeline steps that build or render"
            for arg in n.args[:1]:
                words = arg.elts if isinstance(arg, (ast.List, ast.Tuple)) else n.args
                if _cli_reaches_blender(list(words), consts):
                    return "runs a lenscope command that reaches Blender"
    return None


def _gates_blender(fn: ast.FunctionDef) -> bool:
    """A fixture whose ``params`` mark their Blender case ``blender``."""
    return any(isinstance(d, ast.Call) and any(k.arg == "params" and _is_mark(k.value, "blender") for k in d.keywords)
               for d in fn.decorator_list)


def _units(tree: ast.Module) -> dict[str, tuple[ast.FunctionDef, list[ast.expr]]]:
    """Module-level functions and test-class methods: name -> (def, the marks around it)."""
    out = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            out[node.name] = (node, node.decorator_list)
        elif isinstance(node, ast.ClassDef):
            for m in node.body:
                if isinstance(m, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    out[f"{node.name}.{m.name}"] = (m, [*node.decorator_list, *m.decorator_list])
    return out


def _referenced(fn: ast.FunctionDef) -> set[str]:
    """Names a function uses: its arguments (fixtures), loaded names and strings (getfixturevalue)."""
    names = {a.arg for a in fn.args.args + fn.args.kwonlyargs}
    for n in ast.walk(fn):
        if isinstance(n, ast.Name):
            names.add(n.id)
        elif isinstance(n, ast.Constant) and isinstance(n.value, str):
            names.add(n.value)
    return names


def _module_consts(tree: ast.Module) -> dict[str, ast.AST]:
    return {t.id: node.value for node in tree.body if isinstance(node, ast.Assign)
            for t in node.targets if isinstance(t, ast.Name)}


def _bpy_scripts(root: Path) -> set[str]:
    """File names of the helper scripts under ``root`` that import bpy (run in a bpy process)."""
    out = set()
    for p in root.rglob("*.py"):
        if "bpy" not in p.read_text():
            continue
        tree = _parse(p)
        if any(isinstance(n, ast.Import) and any(a.name == "bpy" for a in n.names) for n in ast.walk(tree)):
            out.add(p.name)
    return out


def reaching(path: Path, inherited: dict[str, str], bpy_scripts: set[str]) -> dict[str, str]:
    """Functions of one file that reach Blender (name -> why), given the conftest fixtures that do."""
    text = path.read_text()
    if not inherited and not _may_reach(text, bpy_scripts):
        return {}
    tree = _parse_text(text)
    consts = _module_consts(tree)
    units = _units(tree)
    why = {name: w for name, value in consts.items() if (w := _direct(value, consts, bpy_scripts))}  # scripts
    why |= {name: w for name, (fn, _m) in units.items()
            if not _gates_blender(fn) and (w := _direct(fn, consts, bpy_scripts))}
    refs = {name: sorted(_referenced(fn) - {name}) for name, (fn, _m) in units.items() if not _gates_blender(fn)}
    changed = True
    while changed:  # through the module's helpers and fixtures
        changed = False
        for name, names in refs.items():
            if name in why:
                continue
            hit = next((r for r in names if r in why or r in inherited), None)
            if hit is not None:
                why[name] = f"uses {hit} ({why.get(hit) or inherited[hit]})"
                changed = True
    return why


def unmarked(path: Path, inherited: dict[str, str], bpy_scripts: set[str], rel: str = "") -> list[str]:
    """The tests of one file (``rel`` under the tests folder) that reach Blender without the ``blender``
    marker: 'name: why'."""
    tree = _parse(path)
    module_marks = [n.value for n in tree.body if isinstance(n, ast.Assign)
                    and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in n.targets)]
    if any(_is_mark(v, "blender") for v in module_marks):
        return []
    why = reaching(path, inherited, bpy_scripts)
    units = _units(tree)
    return [f"{name}: {why[name]}" for name, (_fn, marks) in units.items()
            if name.split(".")[-1].startswith("test") and name in why
            and not any(_is_mark(m, "blender") for m in marks) and f"{rel}::{name}" not in NOT_BLENDER]


def violations(root: Path) -> dict[str, list[str]]:
    """Every test file under ``root`` with tests that reach Blender unmarked."""
    scripts = _bpy_scripts(root)
    helpers: dict[str, str] = {}  # functions of the shared helper modules (boxroom.py, ...) that reach Blender
    for h in sorted(root.rglob("*.py")):
        if not h.name.startswith("test_") and h.name != "conftest.py" and h.name not in scripts:
            helpers |= {k: f"{h.name}: {v}" for k, v in reaching(h, {}, scripts).items()}
    conftest: dict[Path, dict[str, str]] = {}
    for c in sorted(root.rglob("conftest.py"), key=lambda p: len(p.parts)):
        above = {k: v for d, fx in conftest.items() if d in c.parent.parents for k, v in fx.items()}
        conftest[c.parent] = {**above, **reaching(c, {**helpers, **above}, scripts)}
    out = {}
    for p in sorted(root.rglob("test_*.py")):
        if p.resolve() == Path(__file__).resolve():  # this file names what it looks for
            continue
        inherited = {**helpers, **{k: v for d, fx in conftest.items() if d == p.parent or d in p.parent.parents
                                   for k, v in fx.items()}}
        rel = p.relative_to(root).as_posix()
        bad = unmarked(p, inherited, scripts, rel)
        if bad:
            out[rel] = bad
    return out


def test_every_test_that_reaches_blender_is_marked() -> None:
    assert violations(TESTS) == {}


def test_cycles_and_ray_tests_are_blender_tests() -> None:
    # a Cycles render and the farm's Ray cluster both run in Blender workers
    bad = []
    for p in sorted(TESTS.rglob("test_*.py")):
        tree = _parse(p)
        module = [n.value for n in tree.body if isinstance(n, ast.Assign)
                  and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in n.targets)]
        if any(_is_mark(v, "blender") for v in module):
            continue
        for name, (_fn, marks) in _units(tree).items():
            if any(_is_mark(m, k) for m in [*marks, *module] for k in ("cycles", "ray")) \
                    and not any(_is_mark(m, "blender") for m in marks):
                bad.append(f"{p.relative_to(TESTS)}::{name}")
    assert bad == []


def test_the_check_sees_an_unmarked_blender_test(tmp_path: Path) -> None:
    (tmp_path / "conftest.py").write_text(
        "import pytest\n\n@pytest.fixture\ndef built(tmp_path):\n    return run_worker({'kind': 'build'}, tmp_path)\n")
    (tmp_path / "rooms.py").write_text("def built_room(d):\n    return run_worker({'kind': 'build'}, d)\n")
    (tmp_path / "test_a.py").write_text(
        "import pytest\nfrom rooms import built_room\nSTEPS = ['spec', 'mesh']\n\n"
        "def test_helper_module(tmp_path):\n    built_room(tmp_path)\n\n"
        "def helper():\n    import bpy\n\n"
        "def test_helper():\n    helper()\n\n"
        "def test_fixture(built):\n    pass\n\n"
        "def test_all_steps(job):\n    run_scene(job, show=False)\n\n"
        "def test_cli():\n    main(['scene', '--seed', '1', '--steps', 'spec,render'])\n\n"
        "def test_safe_steps(job):\n    run_scene(job, STEPS[:1], show=False)\n\n"
        "def test_safe_cli():\n    main(['scene', '--seed', '1', '--steps', 'spec'])\n\n"
        "@pytest.mark.blender\ndef test_marked():\n    helper()\n")
    got = violations(tmp_path)
    assert sorted(v.split(":")[0] for v in got["test_a.py"]) == ["test_all_steps", "test_cli", "test_fixture",
                                                               "test_helper", "test_helper_module"]
    (tmp_path / "test_a.py").write_text("import pytest\npytestmark = [pytest.mark.blender]\n\n"
                                        "def test_x():\n    import bpy\n")
    assert violations(tmp_path) == {}

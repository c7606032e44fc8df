"""The code's shape: compiled kernels take named bundles, the front door exports the pipeline."""

import ast
import os
import re
import subprocess
import sys

import pytest

import ndso

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SRC = os.path.join(ROOT, "src", "ndso")
#: the 1 kHz controller step keeps flat arguments on purpose (Numba's dispatch cost per argument)
HOT_PATH = {("controller.py", "_core"), ("controller.py", "_step_at"), ("collision/controller.py", "_avoid_step")}
MAX_KERNEL_PARAMETERS = 15


def _compiled_kernels():
    for folder, _, files in os.walk(SRC):
        for name in files:
            if not name.endswith(".py"):
                continue
            path = os.path.join(folder, name)
            tree = ast.parse(open(path, encoding="utf-8").read(), path)
            for node in ast.walk(tree):
                if isinstance(node, ast.FunctionDef) and any(
                    "njit" in ast.unparse(d) or "jit" in ast.unparse(d) for d in node.decorator_list
                ):
                    yield os.path.relpath(path, SRC), node


def test_compiled_kernels_take_few_parameters():
    kernels = list(_compiled_kernels())
    assert len(kernels) > 20  # the walk finds the kernels
    wide = [
        (path, node.name, len(node.args.args))
        for path, node in kernels
        if len(node.args.args) > MAX_KERNEL_PARAMETERS and (path, node.name) not in HOT_PATH
    ]
    assert not wide, wide


def test_front_door_exports_the_pipeline():
    import ndso

    for name in ndso.__all__:
        assert getattr(ndso, name) is not None, name
    res = ndso.simulate(ndso.tasks.paper_pentagram(duration=4.0), ndso.SchemeSettings(),
                        options=ndso.SimulationOptions(duration=0.2))  # fmt: skip
    assert res.t[-1] == pytest.approx(0.2)
    with pytest.raises(AttributeError, match="no attribute 'simulat'"):
        ndso.simulat  # noqa: B018


def test_import_ndso_is_light():
    """`import ndso` loads neither Numba nor Matplotlib: the CLI's --help starts fast."""
    code = "import sys, ndso; print('numba' in sys.modules, 'matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_no_reference_to_a_file_users_do_not_have():
    hits = []
    for folder in ("src", "docs", "examples", "benchmarks", "tests"):
        for base, _, files in os.walk(os.path.join(ROOT, folder)):
            for name in files:
                if name.endswith((".py", ".md", ".yaml")) and name != "test_structure.py":  # this test names it
                    text = open(os.path.join(base, name), encoding="utf-8").read()
                    if re.search(r"\bSPEC\b", text):
                        hits.append(os.path.join(base, name))
    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    assert not re.search(r"\bSPEC\b", text)
    assert not hits, hits


def test_limit_errors_carry_their_data():
    lim = ndso.paper_limits("table1")["L"]
    with pytest.raises(ndso.LimitError) as err:
        lim.check_state(lim.angle_upper + 0.1)
    e = err.value
    assert (e.arm, e.joint, e.level) == ("L", 1, "angle")
    assert e.value == pytest.approx(lim.angle_upper[0] + 0.1) and e.upper == pytest.approx(lim.angle_upper[0])
    with pytest.raises(ndso.LimitError) as err:
        ndso.JointLimits(lim.angle_upper, lim.angle_lower, lim.velocity_lower, lim.velocity_upper,
                         lim.acceleration_lower, lim.acceleration_upper, name="X")  # fmt: skip
    assert (err.value.arm, err.value.joint, err.value.level) == ("X", 1, "angle")


def test_a_task_names_the_arm_its_limits_bound_not_the_limits_own_label():
    """Limits labelled "L" (the paper's table) given to an arm "A": a state outside them names arm A."""
    import numpy as np

    arms = ndso.MultiArm([ndso.pa10_chain("A")])
    lim = ndso.paper_limits("table1")["L"]
    q0 = np.zeros(7)  # joint 4 of table 1 starts above 0
    with pytest.raises(ndso.LimitError) as err:
        ndso.Task(arms, [ndso.paths.circle(arms.positions(q0), radius=0.01, duration=1.0)], [lim], q0)
    assert err.value.arm == "A" and "arm 'A'" in str(err.value)


def _module_imports(name: str, path: str, modules: set[str]) -> set[str]:
    """The ndso modules ``name`` imports when it is loaded (module level, outside ``if TYPE_CHECKING``)."""
    package = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
    found: set[str] = set()

    def visit(body):
        for node in body:
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                continue
            if isinstance(node, ast.If | ast.Try):
                visit(node.body)
                for handler in getattr(node, "handlers", []):
                    visit(handler.body)
                visit(node.orelse)
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names if a.name.startswith("ndso"))
            elif isinstance(node, ast.ImportFrom):
                base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                if mod.startswith("ndso"):
                    found.add(mod)
                    found.update(f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in modules)

    visit(ast.parse(open(path, encoding="utf-8").read(), path).body)
    loaded = set()  # importing a.b.c runs a and a.b first; a module's own parents are loaded before it
    for dep in found:
        parts = dep.split(".")
        for i in range(1, len(parts) + 1):
            m = ".".join(parts[:i])
            if m in modules and m != name and not name.startswith(m + "."):
                loaded.add(m)
    return loaded


def test_no_import_cycles():
    """No module imports, through others, one that imports it back (any of them would then fail when imported first)."""
    paths = {}
    for folder, _, files in os.walk(SRC):
        for f in files:
            if f.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, f), os.path.dirname(SRC))[:-3].replace(os.sep, ".")
                paths[rel.removesuffix(".__init__")] = os.path.join(folder, f)
    graph = {m: _module_imports(m, p, set(paths)) for m, p in paths.items()}
    cycles = []
    for start in graph:  # a path from a module back to itself
        stack, seen = [(start, [start])], set()
        while stack:
            node, trail = stack.pop()
            for nxt in graph[node]:
                if nxt == start:
                    cycles.append(" → ".join([*trail, start]))
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, [*trail, nxt]))
    assert not cycles, cycles[:3]

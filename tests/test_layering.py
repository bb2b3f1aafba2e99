"""Import rules of the product card: truth (flightsim) never imports flight software (gnc), vehicles or runs,
and neither flightsim nor gnc imports matplotlib (plots live in runs/)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module.split(".")[0]


def _check(pkg, forbidden):
    bad = []
    for f in (ROOT / pkg).rglob("*.py"):
        for m in _imports(f):
            if m in forbidden:
                bad.append(f"{f.relative_to(ROOT)} imports {m}")
    return bad


def test_flightsim_never_imports_gnc_vehicles_runs_or_matplotlib():
    assert _check("flightsim", {"gnc", "vehicles", "runs", "matplotlib"}) == []


def test_gnc_never_imports_runs_or_matplotlib():
    assert _check("gnc", {"runs", "matplotlib"}) == []


def test_vehicles_only_import_flightsim():
    assert _check("vehicles", {"gnc", "runs", "matplotlib"}) == []


def test_the_rule_checker_can_fail(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text("import matplotlib.pyplot as plt\nfrom gnc import x\n")
    global ROOT
    old, ROOT = ROOT, tmp_path
    try:
        assert len(_check("pkg", {"gnc", "matplotlib"})) == 2
    finally:
        ROOT = old


# -- runs/ by role: the libraries (wiring, commands, plots, the scripting library) never import the scripts (the
# studies, the benchmarks, the command line's entry point), so a study or a benchmark can change without touching
# what the commands, the scripts of docs/scripting.md and the tests fly.
LIBRARIES = ("runs/wiring", "runs/commands", "runs/plots", "runs/closedloop.py")
SCRIPTS = ("runs.studies", "runs.bench", "runs.cli")


def _modules(path):
    """Full names of what a file imports: ``import a.b`` -> a.b, ``from a import b`` -> a.b."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                yield f"{node.module}.{a.name}"


def _role_violations(root, libraries=LIBRARIES, scripts=SCRIPTS):
    bad = []
    for lib in libraries:
        p = root / lib
        for f in ([p] if p.suffix == ".py" else sorted(p.rglob("*.py"))):
            for m in _modules(f):
                if any(m == s or m.startswith(s + ".") for s in scripts):
                    bad.append(f"{f.relative_to(root)} imports {m}")
    return bad


def test_libraries_of_runs_never_import_its_scripts():
    assert _role_violations(ROOT) == []


def test_the_wiring_never_imports_a_command():
    """The wiring, the plots and the scripting library are what the commands are built on: a command module may
    import them, never the other way round (``runs.wiring.design`` / ``replan`` and ``runs.plots.ascent`` hold the
    helpers the wiring once imported from ``runs.commands``)."""
    assert _role_violations(ROOT, libraries=("runs/wiring", "runs/plots", "runs/closedloop.py"),
                            scripts=("runs.commands",)) == []


def test_the_role_checker_can_fail(tmp_path):
    (tmp_path / "runs" / "wiring").mkdir(parents=True)
    (tmp_path / "runs" / "wiring" / "m.py").write_text(
        "from runs.studies import design_sweep\nfrom runs import bench\nimport runs.cli\nfrom runs.plots import grid\n")
    assert len(_role_violations(tmp_path, libraries=("runs/wiring",))) == 3
    (tmp_path / "runs" / "wiring" / "c.py").write_text(
        "from runs.commands.design import build_model\nimport runs.commands.replan\nfrom runs.wiring import design\n")
    assert len(_role_violations(tmp_path, libraries=("runs/wiring",), scripts=("runs.commands",))) == 2

"""The layout the architecture (docs/architecture.md) promises, checked on the source.

* the import graph of the project's modules has no cycle (an import of ``a.b.c`` also runs
  the packages ``a`` and ``a.b``, so it counts as an edge to them too);
* no module imports a project module inside a function (lazy imports are for optional heavy
  dependencies only);
* the layers: the library never imports the applications; the robot system never imports
  pymunk or a simulation module; pure simulation code never imports gymnasium;
* the installed distribution's only top-level import name is ``reflex_gym``, every package is
  in the wheel with its data files;
* no file refers to a document that is not in the repository.
"""

from __future__ import annotations

import ast
import importlib.metadata
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: source folder -> the package name it installs as (pyproject.toml's package-dir)
PACKAGE_DIRS = {
    "reflex_gym": "reflex_gym",
    "agents": "reflex_gym.agents",
    "hardware": "reflex_gym.hardware",
    "train": "reflex_gym.train",
}
#: optional heavy dependencies a function may import lazily
LAZY_OK = ("matplotlib", "stable_baselines3", "sb3_contrib", "torch", "tracemalloc", "ray")


def _module_files() -> dict[str, Path]:
    out = {}
    for folder, package in PACKAGE_DIRS.items():
        base = ROOT / folder
        for path in base.rglob("*.py"):
            rel = path.relative_to(base).with_suffix("")
            parts = list(rel.parts)
            if parts[0] in ("agents", "hardware", "train") and folder == "reflex_gym":
                continue  # not there, but never mix the mapped folders in
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join([package, *parts])] = path
    return out


MODULES = _module_files()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if _is_package(module) else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> list[tuple[str, int, bool]]:
    """(imported module, line, inside a function) for every import outside TYPE_CHECKING."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    found: list[tuple[str, int, bool]] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                continue
            inner = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, ast.Import):
                found.extend((a.name, child.lineno, in_function) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                target = _resolve(module, child)
                for a in child.names:
                    sub = f"{target}.{a.name}"
                    found.append((sub if sub in MODULES else target, child.lineno, in_function))
            visit(child, inner)

    visit(tree, False)
    return found


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for m in MODULES:
        parts_m = m.split(".")
        ancestors = {".".join(parts_m[:k]) for k in range(1, len(parts_m))}
        for target, _, _ in _imports(m):
            if target in MODULES and target != m:
                graph[m].add(target)
            parts = target.split(".")
            for k in range(1, len(parts)):  # the packages the import runs first...
                name = ".".join(parts[:k])
                # ... except m's own, which Python has run (or is running) before m
                if name in MODULES and name not in ancestors:
                    graph[m].add(name)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]
    sys.setrecursionlimit(10_000)

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            strong(v)
    return out


def test_the_module_list_covers_the_packages():
    assert "reflex_gym.motion.robot_system" in MODULES
    assert "reflex_gym.agents.frontier" in MODULES
    assert "reflex_gym.hardware.s300.protocol" in MODULES
    assert "reflex_gym.train.training" in MODULES


def test_the_import_graph_has_no_cycle():
    assert _cycles(_graph()) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_project_import_is_hidden_in_a_function():
    hidden = [
        f"{m}:{line}: {target}"
        for m in MODULES
        for target, line, in_function in _imports(m)
        if in_function and not target.startswith(LAZY_OK)
    ]
    assert hidden == []


def _imports_of(prefix: str) -> dict[str, set[str]]:
    return {
        m: {t for t, _, _ in _imports(m)}
        for m in MODULES
        if m == prefix or m.startswith(prefix + ".")
    }


def test_the_library_never_imports_the_applications():
    apps = ("reflex_gym.apps",)
    for m, targets in _imports_of("reflex_gym").items():
        if m.startswith("reflex_gym.apps"):
            continue
        bad = {t for t in targets if t.startswith(apps)}
        assert not bad, f"{m} imports the application layer: {sorted(bad)}"


def test_the_core_never_imports_agents_hardware_or_training():
    outer = ("reflex_gym.agents", "reflex_gym.hardware", "reflex_gym.train", "reflex_gym.apps")
    for m, targets in _imports_of("reflex_gym").items():
        if m.startswith(outer):
            continue
        bad = {t for t in targets if t.startswith(outer)}
        assert not bad, f"{m} imports {sorted(bad)}"


def test_the_robot_system_imports_no_simulation_and_no_pymunk():
    for prefix in ("reflex_gym.motion", "reflex_gym.backend", "reflex_gym.mapping"):
        for m, targets in _imports_of(prefix).items():
            bad = {
                t for t in targets if t.startswith(("pymunk", "reflex_gym.sim", "reflex_gym.world"))
            }
            assert not bad, f"{m} imports {sorted(bad)}"


def test_pure_simulation_code_never_imports_gymnasium():
    pure = ("world", "sim", "mapping", "motion", "localization", "geometry", "scan", "robot")
    for p in pure:
        for m, targets in _imports_of(f"reflex_gym.{p}").items():
            assert not {t for t in targets if t.startswith("gymnasium")}, m


def test_the_installed_distribution_has_one_top_level_name():
    dist = importlib.metadata.distribution("reflex-gym")
    assert dist.read_text("top_level.txt").split() == ["reflex_gym"]
    names = {k for k, v in importlib.metadata.packages_distributions().items() if "reflex-gym" in v}
    assert names == {"reflex_gym"}


def test_the_wheel_holds_reflex_gym_only_with_every_package_and_its_data(tmp_path):
    # build from a copy: setuptools writes build/ and *.egg-info beside the sources
    src = tmp_path / "src"
    shutil.copytree(
        ROOT,
        src,
        ignore=shutil.ignore_patterns(".*", "out", "build", "__pycache__", "*.egg-info"),
    )
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
         "-w", str(tmp_path), str(src)],
        check=True, capture_output=True, cwd=tmp_path,
    )  # fmt: skip
    (wheel,) = tmp_path.glob("reflex_gym-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert {n.split("/")[0] for n in names} == {
        "reflex_gym",
        wheel.name.split("-py")[0] + ".dist-info",
    }
    packages = {m for m in MODULES if _is_package(m)}
    in_wheel = {
        n[: -len("/__init__.py")].replace("/", ".") for n in names if n.endswith("/__init__.py")
    }
    assert packages <= in_wheel, f"missing from the wheel: {sorted(packages - in_wheel)}"
    for data in (
        "reflex_gym/world/data/worlds/thesis-corridor.yaml",
        "reflex_gym/agents/data/learned/config.yaml",
        "reflex_gym/train/hyperparams/ppo.yml",
        "reflex_gym/train/hyperparams/a2c.yml",
        "reflex_gym/train/hyperparams/rllib-ppo.yml",
        "reflex_gym/train/hyperparams/maskable_ppo.yml",
    ):
        assert data in names
    assert not any(n.startswith(("bench/", "tests/")) for n in names)


def _repository_files() -> list[Path]:
    out = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    return [
        ROOT / f
        for f in out
        if Path(f).suffix in (".py", ".md", ".yml", ".yaml", ".toml", ".c", ".ino", "")
    ]


def test_no_file_cites_a_document_outside_the_repository():
    outside = re.compile(r"SPEC\.md|\.\./shared|seeds/000_")
    bad = []
    for path in _repository_files():
        if not path.is_file() or path.name == "test_architecture.py":
            continue
        for k, line in enumerate(
            path.read_text(encoding="utf-8", errors="replace").splitlines(), 1
        ):
            if outside.search(line):
                bad.append(f"{path.relative_to(ROOT)}:{k}")
    assert bad == []


def test_links_in_the_documents_point_at_files_that_exist():
    link = re.compile(r"\]\((?!https?://|#)([^)#\s]+)")
    missing = []
    for path in _repository_files():
        if path.suffix != ".md" or not path.is_file():
            continue
        for target in link.findall(path.read_text(encoding="utf-8")):
            if not (path.parent / target).exists():
                missing.append(f"{path.relative_to(ROOT)} -> {target}")
    assert missing == []

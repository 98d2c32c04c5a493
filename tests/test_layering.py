"""Layering: kernels import only warp (and each other); assets know nothing of the simulator above them."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module if node.module.startswith("warp_nutbolt") else node.module.split(".")[0])
    return names


def test_kernels_import_only_warp():
    """Kernels may share each other's Warp functions, nothing from the layers above."""
    for path in (ROOT / "kernels").glob("*.py"):
        others = {n for n in _imports(path) if not n.startswith("warp_nutbolt.kernels")}
        assert others <= {"warp", "__future__"}, path


def test_assets_do_not_import_upper_layers():
    for path in (ROOT / "assets").glob("*.py"):
        upper = {n for n in _imports(path) if n.startswith("warp_nutbolt") and not n.startswith("warp_nutbolt.assets")}
        assert not upper, (path, upper)


GENERIC = {"warp_nutbolt.io.atomic_write", "warp_nutbolt.io.checkpoint", "warp_nutbolt.config.errors", "warp_nutbolt.io.lineage"}
"""Our modules that know nothing of a task: atomic files, checkpoint files, the config error, lineage."""


def test_learner_imports_no_task_module():
    """ppo/ trains any VecEnv it is handed (learners/ppo/vec_env.py): it imports none of the task's modules
    (env, configs, simulator, kernels, expert), nor Warp, only its own and the generic ones."""
    for path in (ROOT / "warp_nutbolt" / "learners" / "ppo").glob("*.py"):
        ours = {n for n in _imports(path) if n.startswith("warp_nutbolt")}
        task = {n for n in ours if not n.startswith("warp_nutbolt.learners.ppo") and n not in GENERIC}
        assert not task, (path.name, task)
        assert "warp" not in _imports(path), path.name


THREAD_MODEL_KERNELS = {"warp_nutbolt.kernels.helix"}
"""Kernel modules that belong to one thread model (warp_nutbolt/sim/thread_models/)."""


def test_only_thread_models_import_their_kernels():
    """A thread model is one module in thread_models/ beside its kernels; the simulator, the env
    and the rest reach it through the ThreadModel interface (kernels may share its functions)."""
    package = ROOT / "warp_nutbolt"
    for path in package.rglob("*.py"):
        if path.parent.name == "thread_models" or path.parent.name == "kernels":
            continue
        assert not (_imports(path) & THREAD_MODEL_KERNELS), path.relative_to(ROOT)


def test_env_does_not_touch_solver_internals():
    """tasks/unscrew.py asks the simulator (state_arrays, after_reset), never its solver."""
    tree = ast.parse((ROOT / "warp_nutbolt" / "tasks" / "unscrew.py").read_text())
    touched = {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute) and node.attr in ("solver", "mjw_model", "mjw_data")}
    assert not touched


PACKAGE_DIRS = {"warp_nutbolt": ROOT / "warp_nutbolt", "warp_nutbolt.kernels": ROOT / "kernels", "warp_nutbolt.assets": ROOT / "assets", "warp_nutbolt.viewer": ROOT / "viewer"}
"""pyproject.toml's package-dir: kernels/, assets/ and viewer/ install inside warp_nutbolt."""


def _our_modules() -> dict[str, Path]:
    modules = {}
    for prefix, folder in PACKAGE_DIRS.items():
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder)
            if prefix == "warp_nutbolt" and rel.parts[0] in ("kernels", "assets", "viewer"):
                continue  # links a copied checkout may hold to the folders above
            modules[".".join([prefix] + [p for p in rel.with_suffix("").parts if p != "__init__"])] = path
    return modules


def _imported_modules(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """Every module of ours that `path` imports, at its top or inside a function."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            candidates = [module] + [f"{module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            candidates = [a.name for a in node.names]
        else:
            continue
        found |= {c for c in candidates if c in modules and c != name}
    return found


def test_no_import_cycles():
    """No module of ours reaches itself through the modules it imports, lazily or not: the env
    knows nothing of the expert (tasks/make_env hands it the expert's start bank), and the hardware
    modules share the trajectory's sidecar through hardware/sidecar.py."""
    modules = _our_modules()
    graph = {name: _imported_modules(name, path, modules) for name, path in modules.items()}
    cycles = []
    for start in graph:
        stack, seen = [(start, (start,))], set()
        while stack:
            node, path = stack.pop()
            for nxt in graph[node]:
                if nxt == start:
                    cycles.append(" -> ".join(path + (start,)))
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, path + (nxt,)))
    assert not cycles, "\n".join(sorted(cycles)[:10])
    assert "warp_nutbolt.experts.rollout" not in graph["warp_nutbolt.tasks.unscrew"] and "warp_nutbolt.experts.unscrew_expert" not in graph["warp_nutbolt.tasks.unscrew"]


def test_packages_stay_small_and_modules_short():
    """At most 13 modules directly in any package of ours, and none over 500 lines: a package is
    read as one thing, a module as one idea (STYLE.md)."""
    modules = _our_modules()
    per_package: dict[str, int] = {}
    for name, path in modules.items():
        if path.name != "__init__.py":
            per_package[name.rsplit(".", 1)[0]] = per_package.get(name.rsplit(".", 1)[0], 0) + 1
    crowded = {p: n for p, n in per_package.items() if n > 13}
    assert not crowded, crowded
    long = {name: n for name, path in modules.items() if (n := len(path.read_text().splitlines())) > 500}
    assert not long, long

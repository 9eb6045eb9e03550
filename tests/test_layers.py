"""The package's layout is its architecture: every module under ``aecom_gym/`` imports only its own
layer or lower ones (``LAYERS``), no modules import each other in a cycle, and the hardware
adapter never builds a simulated env (it runs a task on the robot, or on a simulated device).

The imports are read statically with ``ast``: module level, inside functions, under
``TYPE_CHECKING`` and relative ones alike. ``import a.b`` and ``from a.b import c`` count as
importing ``a.b.c`` where that is a module, else ``a.b``; that Python runs ``a/__init__.py``
first does not count (every submodule import does it).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import aecom_gym

PACKAGE = Path(aecom_gym.__file__).parent
ROOT = "aecom_gym"

#: layer -> the module-name prefixes in it, lowest layer first; a module belongs to the layer of
#: its longest matching prefix (``a.b`` matches ``a.b`` and ``a.b.*``; ``aecom_gym`` alone
#: matches only the package's ``__init__``, which registers the env IDs). A module may import
#: its own layer and those listed before it.
LAYERS: dict[str, tuple[str, ...]] = {
    "helpers": ("aecom_gym._cli_args",),  # imports nothing of the package
    "kernels": ("aecom_gym.kernels",),  # the compiled-kernel settings and helpers
    "kinematics": ("aecom_gym.kinematics",),
    "control": ("aecom_gym.control",),
    "plant physics": ("aecom_gym.model", "aecom_gym.model_params", "aecom_gym.friction",
                      "aecom_gym.friction_layout",
                      "aecom_gym.tendons", "aecom_gym.wind", "aecom_gym.dynamics"),
    "tasks": ("aecom_gym.tasks",),
    "envs": ("aecom_gym.envs", "aecom_gym"),  # aecom_gym/__init__.py registers the envs
    "adapters": ("aecom_gym.vector", "aecom_gym.sb3"),
    "baselines": ("aecom_gym.baselines",),
    "deployment": ("aecom_gym.deployment",),
    "hardware": ("aecom_gym.hardware",),
    # the baselines' benchmark, experiments and training are studies of the controllers beside
    # them: they fly learned policies (deployment), read its checkpoints' names (training's
    # resume) and record videos (studies.play)
    "studies": ("aecom_gym.studies", "aecom_gym.baselines.benchmark",
                "aecom_gym.baselines.experiments", "aecom_gym.baselines.training",
                "aecom_gym.baselines.sweep", "aecom_gym.baselines.sweep_summary",
                "aecom_gym.baselines.search",
                "aecom_gym.baselines.resume",
                "aecom_gym.baselines.wind_experiment",
                # CLI aliases: python -m aecom_gym.<name> runs the study of that name
                "aecom_gym.bench", "aecom_gym.hysteresis", "aecom_gym.reversing",
                "aecom_gym.validation", "aecom_gym.pictures", "aecom_gym.play",
                "aecom_gym.stability", "aecom_gym.export"),
}

#: (importer, imported) -> why: imports let through that break the layer order or close a
#: cycle, each with the issue that removes it (none now).
KNOWN_IMPORTS: dict[tuple[str, str], str] = {}

#: module under aecom_gym/hardware/ -> what it calls that builds a simulated env, let through
#: with a comment naming the issue that removes it (none now: the simulated plant steps the sim
#: env's own plant, ``aecom_gym.envs.plant.SimPlant``, rather than a ``gym.make``'d env).
KNOWN_SIM_ENVS: dict[str, set[str]] = {}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


SOURCES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
TREES = {name: ast.parse(path.read_text(), str(path)) for name, path in SOURCES.items()}


def _resolve(name: str) -> str | None:
    """The package module ``name`` stands for: itself, else its longest prefix that is one."""
    while name and name not in SOURCES:
        name = name.rpartition(".")[0]
    return name or None


def imports_of(module: str, tree: ast.AST) -> set[str]:
    """The package modules that ``module`` imports, anywhere in its source."""
    is_package = SOURCES[module].name == "__init__.py"
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(_resolve(alias.name) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = module.split(".")
                package = package[:len(package) - node.level + is_package]
                base = ".".join(package + ([base] if base else []))
            found.update(_resolve(f"{base}.{alias.name}") for alias in node.names)
    found.discard(None)
    found.discard(module)
    return {m for m in found if m == ROOT or m.startswith(ROOT + ".")}


GRAPH = {name: imports_of(name, tree) for name, tree in TREES.items()}
ORDER = list(LAYERS)


def layer_of(module: str) -> str | None:
    """The layer of ``module``'s longest matching prefix in ``LAYERS`` (None: unmapped)."""
    best, best_len = None, -1
    for layer, prefixes in LAYERS.items():
        for prefix in prefixes:
            matches = module == prefix or (prefix != ROOT and module.startswith(prefix + "."))
            if matches and len(prefix) > best_len:
                best, best_len = layer, len(prefix)
    return best


def upward_imports(graph: dict[str, set[str]]) -> dict[tuple[str, str], str]:
    """(importer, imported) -> "its layer -> the higher one" for each import of a higher layer
    (modules without a layer are ``test_every_module_has_a_layer``'s)."""
    rank = {m: ORDER.index(layer) for m in graph if (layer := layer_of(m))}
    return {(m, d): f"{layer_of(m)} -> {layer_of(d)}" for m, deps in graph.items() if m in rank
            for d in deps if d in rank and rank[d] > rank[m]}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _without_known(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    return {m: {d for d in deps if (m, d) not in KNOWN_IMPORTS} for m, deps in graph.items()}


def test_every_module_has_a_layer():
    unmapped = [m for m in SOURCES if layer_of(m) is None]
    assert not unmapped, f"add these to LAYERS: {unmapped}"


def test_imports_only_go_down():
    upward = {pair: how for pair, how in upward_imports(GRAPH).items()
              if pair not in KNOWN_IMPORTS}
    assert not upward, "imports of a higher layer:\n" + "\n".join(
        f"  {a} imports {b} ({how})" for (a, b), how in sorted(upward.items()))


def test_no_import_cycles():
    found = cycles(_without_known(GRAPH))
    assert not found, "import cycles:\n" + "\n".join("  " + " <-> ".join(c) for c in found)


def test_known_imports_are_still_there():
    # an entry whose import is gone must go too, or it would excuse the next one
    stale = [pair for pair in KNOWN_IMPORTS if pair[1] not in GRAPH.get(pair[0], ())]
    assert not stale, f"remove from KNOWN_IMPORTS: {stale}"


#: the simulator's env modules: every class named ``*Env`` in them is a simulated env
SIM_ENV_MODULES = ("aecom_gym.envs", "aecom_gym.vector", "aecom_gym.sb3")


def _sim_env_names() -> set[str]:
    """What building a simulated env calls: the registered AeCoM entry points (envs and vector
    envs), their bases in the package, and the ``*Env`` classes of ``SIM_ENV_MODULES``."""
    import gymnasium as gym

    names = {node.name for m, tree in TREES.items() for node in tree.body
             if isinstance(node, ast.ClassDef) and node.name.endswith("Env")
             and any(m == p or m.startswith(p + ".") for p in SIM_ENV_MODULES)}
    for spec in gym.registry.values():
        if spec.namespace == "AeCoM":
            for entry in (spec.entry_point, spec.vector_entry_point):
                if isinstance(entry, str):
                    names.add(entry.partition(":")[2])
    classes = {node.name: node for tree in TREES.values() for node in ast.walk(tree)
               if isinstance(node, ast.ClassDef)}
    todo = list(names)
    while todo:  # the registered classes' bases defined in the package, transitively
        for base in getattr(classes.get(todo.pop()), "bases", ()):
            base = base.id if isinstance(base, ast.Name) else getattr(base, "attr", None)
            if base in classes and base not in names and base.endswith("Env"):
                names.add(base)
                todo.append(base)
    return names


def sim_envs_built(tree: ast.AST, env_names: set[str]) -> set[str]:
    """What in ``tree`` builds a simulated env: ``gym.make`` or ``gym.make_vec`` (through
    whatever name gymnasium is bound to), or a call of one of ``env_names``."""
    gym_names, make_names = set(), {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            gym_names.update(a.asname or a.name for a in node.names if a.name == "gymnasium")
        elif isinstance(node, ast.ImportFrom) and node.module == "gymnasium":
            make_names.update({a.asname or a.name: a.name for a in node.names
                               if a.name in ("make", "make_vec")})
    built = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        called = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) \
                and f.value.id in gym_names and f.attr in ("make", "make_vec"):
            built.add(f"gym.{f.attr}")
        elif isinstance(f, ast.Name) and f.id in make_names:
            built.add(f"gym.{make_names[f.id]}")
        elif called in env_names:
            built.add(called)
    return built


def test_hardware_builds_no_sim_env():
    env_names = _sim_env_names()
    assert {"HoverBendEnv", "AecomEnv", "AecomVectorEnv"} <= env_names  # the scan sees them
    built = {m: sim_envs_built(tree, env_names) for m, tree in TREES.items()
             if m.startswith(f"{ROOT}.hardware")}
    built = {m: b for m, b in built.items() if b}
    new = {m: b - KNOWN_SIM_ENVS.get(m, set()) for m, b in built.items()}
    assert not any(new.values()), f"hardware modules that build a sim env: {new}"
    stale = {m: b - built.get(m, set()) for m, b in KNOWN_SIM_ENVS.items()}
    assert not any(stale.values()), f"gone, remove from KNOWN_SIM_ENVS: {stale}"


@pytest.mark.parametrize("source, expect", [
    ("import gymnasium as g\ng.make('AeCoM/hover-bend-v0')", {"gym.make"}),
    ("from gymnasium import make_vec as mv\nmv('AeCoM/hover-bend-v0', 2)", {"gym.make_vec"}),
    ("from aecom_gym.envs import hover_bend\nhover_bend.HoverBendEnv()", {"HoverBendEnv"}),
    ("from aecom_gym.envs.hover_bend import HoverBendEnv\nisinstance(x, HoverBendEnv)", set()),
])
def test_the_sim_env_scan_sees_each_way_to_build_one(source, expect):
    assert sim_envs_built(ast.parse(source), _sim_env_names()) == expect


def test_the_import_scan_reads_function_level_and_relative_imports():
    tree = ast.parse("def f():\n    from ..envs import hover_bend\n    from .pcc import x\n"
                     "    import aecom_gym.tasks.state\n    from aecom_gym import wind\n")
    assert imports_of("aecom_gym.kinematics.rotations", tree) == {
        "aecom_gym.envs.hover_bend", "aecom_gym.kinematics.pcc", "aecom_gym.tasks.state",
        "aecom_gym.wind"}


def test_an_upward_import_or_a_cycle_would_fail():
    graph = {m: set(deps) for m, deps in GRAPH.items()}
    graph["aecom_gym.kinematics.pcc"].add("aecom_gym.envs.hover_bend")  # kinematics -> envs
    graph["aecom_gym.envs.hover_bend"].add("aecom_gym.kinematics.pcc")  # and back
    assert upward_imports(graph)[("aecom_gym.kinematics.pcc", "aecom_gym.envs.hover_bend")] \
        == "kinematics -> envs"
    assert any({"aecom_gym.kinematics.pcc", "aecom_gym.envs.hover_bend"} <= set(c)
               for c in cycles(graph))


def test_the_kernel_cache_digest_covers_every_module_a_kernel_can_reach():
    """The compiled kernels' cache folder is keyed to a digest of the source they can reach
    (``aecom_gym.kernels.cache_dir``): every module of the envs' layer and below, as a kernel
    module imports only those; what it leaves out is above the envs."""
    from aecom_gym.kernels import digested_sources

    covered = {_module_name(p) for p in digested_sources()}
    envs = ORDER.index("envs")
    missing = [m for m in SOURCES if ORDER.index(layer_of(m)) <= envs and m not in covered]
    assert not missing, f"kernels can reach these, the cache digest must cover them: {missing}"
    left_out = set(SOURCES) - covered
    assert "aecom_gym.studies.reversing" in left_out and "aecom_gym.baselines.training" in left_out
    assert all(ORDER.index(layer_of(m)) > envs for m in left_out)

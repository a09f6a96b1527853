"""The package's layers: no import cycle among its modules (imports inside functions count too),
the renderer never imports the bench (only the CLI and the tools do), and importing a module
changes nothing outside it."""
import ast
import os
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "wspd_cl"


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The package's modules that path imports, anywhere in it (absolute or relative)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in modules:      # a name inside a module: the module
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


def import_graph() -> dict[str, set[str]]:
    paths = sorted(PACKAGE.rglob("*.py"))
    modules = {module_name(p) for p in paths}
    graph = {module_name(p): imports_of(p, modules) for p in paths}
    for m in graph:          # importing a.b imports its package a first: not an edge of a cycle
        graph[m] = {t for t in graph[m] if not m.startswith(t + ".")}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_imports_and_finds_cycles():
    """The checker itself: it finds the package's known edges and a cycle where there is one."""
    graph = import_graph()
    assert "wspd_cl.methods.base" in graph["wspd_cl.methods.brute"]
    assert "wspd_cl.methods.brute" in graph["wspd_cl.methods"]     # inside _registry()
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle_among_the_modules():
    assert cycles(import_graph()) == []


# The layers, in order (CONTRIBUTING.md's table): a module imports only modules of its own layer
# and of the layers before it; the entry points (ENTRY_POINTS) may import any.
LAYERS = ("base", "device", "scene", "structures", "tracing", "methods", "pipeline", "images",
          "truth", "bench", "tools")
ENTRY_POINTS = ("__init__.py", "__main__.py", "cli.py")


def layer_of(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def test_every_module_is_in_a_layer_folder_but_the_entry_points():
    loose = sorted(p.name for p in PACKAGE.glob("*.py") if p.name not in ENTRY_POINTS)
    assert loose == []
    folders = sorted(p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__")
    assert set(folders) <= set(LAYERS), set(folders) - set(LAYERS)


def test_a_layer_imports_only_the_layers_before_it():
    wrong = []
    for module, targets in import_graph().items():
        here = layer_of(module)
        if here is None:
            continue
        for t in targets:
            there = layer_of(t)
            if there is not None and LAYERS.index(there) > LAYERS.index(here):
                wrong.append(f"{module} imports {t}")
    assert wrong == []


def test_the_renderer_never_imports_the_bench():
    """Only the command line (cli.py), the measurement tools (the last layer) and the bench
    itself reach into wspd_cl.bench."""
    graph = import_graph()
    users = {m for m, targets in graph.items() if any(t.startswith("wspd_cl.bench") for t in targets)}
    others = {m for m in users if not m.startswith(("wspd_cl.bench", "wspd_cl.tools"))}
    assert others == {"wspd_cl.cli"}


def run_fresh(code: str, tmp: Path) -> str:
    """code run in a fresh interpreter with tmp as its temporary folder and no ICD vendors
    folder of ours; its stdout (it must exit 0)."""
    env = {k: v for k, v in os.environ.items() if k != "OCL_ICD_VENDORS"}
    env["TMPDIR"] = str(tmp)
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def test_importing_any_module_has_no_side_effects(tmp_path):
    """Every module imported in a fresh interpreter: the environment and the temporary folder
    are as they were (the ICD vendors folder of Intel's runtime is made when devices are first
    listed, not on import)."""
    names = sorted(m for m in import_graph() if m != "wspd_cl.__main__")   # that one runs the CLI
    code = ("import os, sys, tempfile\n"
            "before = (dict(os.environ), sorted(os.listdir(tempfile.gettempdir())))\n"
            f"for m in {names!r}:\n"
            "    __import__(m)\n"
            "after = (dict(os.environ), sorted(os.listdir(tempfile.gettempdir())))\n"
            "sys.exit(0 if before == after else 1)\n")
    run_fresh(code, tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_listing_devices_makes_the_pip_runtimes_visible(tmp_path):
    """The other half of the above: the first listing sets up what the import no longer does
    (with Intel's runtime installed by pip, a vendors folder in the temporary folder)."""
    code = ("import os\n"
            "from wspd_cl.device.opencl import list_devices\n"
            "names = [d.platform for d in list_devices()]\n"
            "print(bool(os.environ.get('OCL_ICD_VENDORS')), any('Intel' in n for n in names))\n")
    vendors_set, intel_listed = run_fresh(code, tmp_path).split()
    assert vendors_set == intel_listed          # Intel's runtime listed exactly when it was set up

"""Each method's parameters are declared once, as its fields (methods/params.py): the fields'
casts and checks, the render options, make_method's checks, the bench's knobs and the README's
methods table are made from the declarations and agree with them; adding a method as
CONTRIBUTING.md says is all it takes."""
import argparse
import dataclasses
import inspect
import pickle
from dataclasses import dataclass

import numpy as np
import pytest

from conftest import ROOT, SCENES, exit_code
from wspd_cl.base.errors import UserError
from wspd_cl.bench.options import add_bench_parser, bench_plan, check_bench_options
from wspd_cl.bench.plan import QUICK_PLAN, BenchPlan, declared_sweeps
from wspd_cl.bench.readme_figures import METHODS_END, METHODS_START
from wspd_cl.cli import add_render_parser, build_parser
from wspd_cl.device.kernel_constants import MAX_TILE
from wspd_cl.methods import (METHODS, MethodSpec, Param, ShadingMethod, bench_params, cli_params,
                             make_method, methods_table, takers)
from wspd_cl.methods.brute import BruteForce
from wspd_cl.methods.wspd_tiles import WspdTiles


def subparser(add) -> argparse.ArgumentParser:
    sub = argparse.ArgumentParser().add_subparsers()
    add(sub)
    return next(iter(sub.choices.values()))


def actions(parser) -> dict[str, argparse.Action]:
    return {a.dest: a for a in parser._actions}


def test_every_field_of_every_method_is_declared_with_its_default():
    for name, spec in METHODS.items():
        fields = {f.name: f for f in dataclasses.fields(spec.cls)} if spec.cls is not None else {}
        declared = {p.name: p for p in spec.params}
        assert len(declared) == len(spec.params), f"{name} declares a parameter twice"
        made_by = set(inspect.signature(spec.make).parameters) - {"seed"}
        assert set(declared) == made_by, name
        for pname, p in declared.items():
            assert fields[pname].default == p.default, (name, pname)
            assert fields[pname].metadata["param"] is p, (name, pname)   # the field is p.field()
        assert set(fields) - set(declared) <= {"seed", "cut"}, name     # cut: wspd or octree-cut
        method = spec.make(seed=0)
        assert repr(pickle.loads(pickle.dumps(method))) == repr(method), name   # distributed


@pytest.mark.parametrize("name, given, message", [
    ("wspd-tiles", {"check_spacing": -1}, "--check-spacing must be 0 or more, got -1"),
    ("wspd-tiles", {"corrections": -2}, "--corrections must be 0 or more, got -2"),
    ("wspd-tiles", {"tile": MAX_TILE + 1},
     f"--tile must be between 1 and {MAX_TILE} pixels, got {MAX_TILE + 1}"),
    ("wspd-tiles", {"pixel_tree": "gpu"}, "--tree-build must be one of device, numpy, got 'gpu'"),
    ("lightcuts", {"max_cut": 0}, "--max-cut must be >= 1, got 0"),
    ("lightcuts", {"error": float("nan")}, "--error must be a finite number >= 0, got nan"),
    ("lightcuts", {"tree_build": "gpu"}, "--tree-build must be one of device, numpy, got 'gpu'"),
    ("wspd-lit", {"error": -0.1}, "--error must be a finite number >= 0, got -0.1"),
    ("wspd-lit", {"record_cuts": -1}, "record_cuts must be a whole number >= 0, got -1"),
    ("wspd", {"eps": 1e-300}, "--eps must lie in [1e-09, 1e+09], got 1e-300"),
    ("slc", {"cut_size": 2.5}, "--cut-size must be a whole number >= 1, got 2.5"),
])
def test_every_method_checks_its_fields_by_their_declarations(name, given, message):
    with pytest.raises(UserError) as exc:
        make_method(name, **given)
    assert str(exc.value) == message


def test_the_fields_are_cast_to_their_declared_kinds():
    tiles = make_method("wspd-tiles", error=1, tile=4.0, check_spacing=np.int64(3),
                        shared_visibility=0)
    assert (type(tiles.error), type(tiles.tile), type(tiles.check_spacing),
            type(tiles.shared_visibility)) == (float, int, int, bool)
    assert (tiles.tile, tiles.check_spacing, tiles.shared_visibility) == (4, 3, False)
    assert type(make_method("wspd", eps=np.float32(0.5)).eps) is float


def test_the_tile_range_is_max_tile():
    """--tile's help and both of its checks (the option's type, the field's) read MAX_TILE."""
    tile = next(p for p in WspdTiles.params if p.name == "tile")
    assert tile.hi == MAX_TILE
    assert f"1 to {MAX_TILE} (default: 8)" in actions(subparser(add_render_parser))["tile"].help
    assert WspdTiles(tile=MAX_TILE).tile == MAX_TILE
    with pytest.raises(UserError, match=f"between 1 and {MAX_TILE} pixels"):
        WspdTiles(tile=MAX_TILE + 1)
    assert tile.type(str(MAX_TILE)) == MAX_TILE
    with pytest.raises(argparse.ArgumentTypeError, match=f"between 1 and {MAX_TILE} pixels"):
        tile.type(str(MAX_TILE + 1))


def test_the_render_options_are_the_declarations():
    render = actions(subparser(add_render_parser))
    for p in cli_params():
        a = render[p.name]
        assert a.option_strings == [p.option] and a.default is None
        assert a.help == p.cli_help(takers(p.name))
        assert a.help.startswith(" / ".join(takers(p.name)) + ": ")
        if p.flag:
            assert a.const == (not p.default)
        else:
            assert a.type is p.type and a.choices == p.choices
    declared = {p.name for p in cli_params()}
    assert declared == {"error", "max_cut", "tree_build", "eps", "tile", "shared_visibility",
                        "check_spacing", "corrections", "cut_size"}
    # Python-only parameters stay off the command line
    assert not {"record_cuts", "record_pairs", "tree_builder", "pixel_tree"} & set(render)


def test_cli_py_names_no_method_parameter():
    source = (ROOT / "wspd_cl" / "cli.py").read_text()
    for p in cli_params():
        assert f'"{p.option}"' not in source and f"args.{p.name}" not in source, p.name


def test_the_bench_options_and_knobs_are_the_declarations():
    bench = actions(subparser(add_bench_parser))
    for p in bench_params("knob"):
        a = bench[p.name]
        assert a.option_strings == [p.option] and a.nargs == "+" and a.type is p.type
        assert all(str(f"{v:g}") in a.help for v in p.sweep)
    for p in bench_params("fixed"):
        assert bench[p.name].option_strings == [p.option] and bench[p.name].nargs is None
    for name, spec in METHODS.items():
        knob = spec.knob_param
        if knob is None:
            assert BenchPlan().knobs(name) == [None]
            continue
        assert BenchPlan().knobs(name) == sorted(set(knob.sweep) | {knob.default})
        assert QUICK_PLAN.knobs(name) == sorted(set(knob.quick_sweep) | {knob.default})
    assert BenchPlan().method_params("lightcuts", 0.1) == {"error": 0.1, "max_cut": 1000}
    assert BenchPlan().method_params("wspd-tiles", 0.1) == {"error": 0.1}


def test_bench_options_replace_the_declared_values():
    parser = build_parser()
    args = parser.parse_args(["bench", "--quick", "--eps", "0.3", "0.6", "--max-cut", "50"])
    check_bench_options(args)
    plan = bench_plan(args)
    assert plan.sweeps["eps"] == (0.3, 0.6) and plan.sweeps["error"] == QUICK_PLAN.sweeps["error"]
    assert plan.knobs("wspd") == [0.3, 0.5, 0.6] and plan.fixed == {"max_cut": 50}


def test_the_readme_methods_table_is_the_generated_one():
    readme = (ROOT / "README.md").read_text()
    assert METHODS_START in readme and METHODS_END in readme
    block = readme.split(METHODS_START, 1)[1].split(METHODS_END, 1)[0]
    assert block == "\n" + methods_table(), ("the README's methods table is stale: run "
                                            "`python -m wspd_cl.bench.readme_figures`")
    for name, spec in METHODS.items():
        row = next(r for r in methods_table().splitlines() if r.startswith(f"| `{name}`"))
        for p in spec.params:
            assert (p.usage() in row) == p.on_cli


# CONTRIBUTING.md, "Adding a method": the class with its declared parameters, its kernel (here
# brute force's), and one registry entry; the command line, make_method, the bench and the
# README table then know it.
GAIN = Param("gain", 1.0, "a parameter of the test's method, {lo} to {hi} (default: {default})",
             lo=0.25, hi=4.0, metavar="G", bench="knob", sweep=(0.5, 2.0), quick_sweep=(0.5,),
             bench_label="gain values")


@dataclass(frozen=True)
class Toy(BruteForce):
    """Brute force with a parameter that changes nothing."""
    gain: float = GAIN.field()
    name = "toy"


@pytest.fixture()
def toy(monkeypatch):
    spec = MethodSpec("toy", Toy, "the test's method", "brute force under another name")
    monkeypatch.setitem(METHODS, "toy", spec)
    return spec


def test_a_new_method_is_one_class_and_one_registry_entry(toy, tmp_path, capsys):
    assert Toy.params == (GAIN,) and make_method("toy", gain=2.0).gain == 2.0
    with pytest.raises(UserError, match="--gain applies to --method toy, not brute"):
        make_method("brute", gain=2.0)
    render = actions(subparser(add_render_parser))
    assert render["gain"].help == ("toy: a parameter of the test's method, 0.25 to 4.0 "
                                   "(default: 1.0)")
    assert "toy" in render["method"].choices
    assert BenchPlan().knobs("toy") == [0.5, 1.0, 2.0]       # (QUICK_PLAN is made at import)
    assert BenchPlan(sweeps=declared_sweeps(quick=True)).knobs("toy") == [0.5, 1.0]
    assert "gain values of toy" in actions(subparser(add_bench_parser))["gain"].help
    assert "| `toy` | `--gain 1.0` | brute force under another name |" in methods_table()
    out = tmp_path / "toy.exr"
    assert exit_code(["render", str(SCENES / "cornell_box.toml"), "--method", "toy", "--gain",
                      "3", "--vpls", "64", "--resolution", "8x8", "-q", "-o", str(out)]) == 0
    assert out.is_file()
    assert exit_code(["render", str(SCENES / "cornell_box.toml"), "--method", "brute",
                      "--gain", "3", "-q", "-o", str(tmp_path / "b.exr")]) == 2
    assert "--gain applies to --method toy, not brute" in capsys.readouterr().err


def test_the_declaration_casts_and_checks_from_python_and_the_command_line(toy, tmp_path, capsys):
    """One declared range (GAIN's): the field refuses what the option refuses, with the same
    message (the option's after argparse's "argument --gain: "), and casts to the kind."""
    message = "must lie in [0.25, 4], got 5.0"
    with pytest.raises(UserError) as exc:
        Toy(gain=5.0)
    assert str(exc.value) == f"--gain {message}"
    for bad in ("2", None, True, float("inf")):
        with pytest.raises(UserError, match="--gain must lie in"):
            Toy(gain=bad)
    assert type(Toy(gain=2).gain) is float and Toy(gain=2).gain == 2.0
    out = tmp_path / "toy.exr"
    for text, error in (("5", f"--gain: {message}"), ("x", "--gain: expected a number, got 'x'"),
                        ("nan", "--gain: must be finite")):
        assert exit_code(["render", str(SCENES / "cornell_box.toml"), "--method", "toy",
                          "--gain", text, "-q", "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert error in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
    assert actions(subparser(add_render_parser))["gain"].type("0.25") == 0.25


def test_a_declaration_is_checked_where_it_is_made():
    with pytest.raises(ValueError, match="the default fails its check"):
        Param("gain", 0.0, lo=0.25, metavar="G")
    with pytest.raises(ValueError, match="a bench parameter is a number with a metavar"):
        Param("where", "device", choices=("device",), bench="fixed", bench_label="where")

    @dataclass(frozen=True)
    class Misnamed(ShadingMethod):
        gain: float = Param("gain2", 1.0).field()
    with pytest.raises(TypeError, match="Misnamed.gain is declared by Param 'gain2'"):
        Misnamed.params


def test_the_readmes_python_example_runs(monkeypatch):
    """README.md's "From Python" block, as a user would paste it (from the checkout's root)."""
    from conftest import pocl_under_test
    readme = (ROOT / "README.md").read_text()
    code = readme.split("```python\n", 1)[1].split("```", 1)[0]
    pocl = pocl_under_test()
    code = code.replace('select_device("pocl")', f'select_device("{pocl.spec}")')
    monkeypatch.chdir(ROOT)
    names: dict = {}
    exec(compile(code, "README.md", "exec"), names)
    ref, fast = names["ref"], names["fast"]
    assert fast.image.shape == (64, 64, 3) and fast.vpls is ref.vpls
    rel = np.linalg.norm(fast.image - ref.image) / np.linalg.norm(ref.image)
    assert 0 < rel < 0.01

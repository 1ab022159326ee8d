"""The package's shape, read with ``ast``: no function over 60 lines of code,
no import cycle among its modules, one definition of each shared fact, and a
shape registry that a new shape joins by its dataclass alone."""

import ast
import dataclasses
import math
from pathlib import Path
from typing import ClassVar, Optional

import numpy as np
import pytest

import lentis as lt
from lentis import optics, scene as scene_module

from conftest import REPO

PACKAGE = REPO / "python" / "lentis"
MAX_LINES = 60


def modules():
    return {("lentis" if p.stem == "__init__" else f"lentis.{p.stem}"): p for p in sorted(PACKAGE.glob("*.py"))}


def code_lines(fn):
    """Lines from ``def`` to the end of the body, less the docstring."""
    n = fn.end_lineno - fn.lineno + 1
    first = fn.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        n -= first.end_lineno - first.lineno + 1
    return n


def test_no_function_is_over_sixty_lines_of_code():
    long = []
    for name, path in modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and code_lines(node) > MAX_LINES:
                long.append(f"{path.name}:{node.lineno} {node.name}: {code_lines(node)} lines")
    assert not long, long


def test_the_length_rule_counts_what_it_says():
    fn = ast.parse('def f():\n    """doc\n\n    more"""\n    a = 1\n    return a\n').body[0]
    assert code_lines(fn) == 3


def imports(name, path, known):
    """The lentis modules that module `name` imports, anywhere in it (lazy imports included)."""
    package = name if path.stem == "__init__" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "lentis"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package if node.level == 1 else package.rsplit(".", node.level - 1)[0]
                base = f"{base}.{node.module}" if node.module else base
            elif node.module and node.module.split(".")[0] == "lentis":
                base = node.module
            else:
                continue
            for a in node.names:   # `from . import x`: the submodule x, or a name of the package
                if a.name.startswith("_core"):
                    continue       # a kernel extension module (C++, imports nothing of lentis)
                out.add(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base)
    return {m for m in out if m in known and m != name}


def graph():
    known = modules()
    return {name: imports(name, path, known) for name, path in known.items()}


def cycles(g):
    """Every strongly connected component with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_no_import_cycle():
    g = graph()
    assert not cycles(g), cycles(g)


def test_the_cycle_check_finds_cycles():
    g = graph()
    assert "lentis.explore" in g["lentis.notebook"]           # the edge that stays
    g["lentis.explore"].add("lentis.notebook")                # the edge that was removed
    assert ["lentis.explore", "lentis.notebook"] in cycles(g)
    assert "lentis._native" in g["lentis"]                     # the package imports the kernel modules' loader
    assert any("lentis" in c for c in cycles({**g, "lentis._native": g["lentis._native"] | {"lentis"}}))


def test_one_scene_hash():
    defs = [f"{p.name}:{n.lineno}" for p in PACKAGE.glob("*.py")
            for n in ast.walk(ast.parse(p.read_text(encoding="utf-8")))
            if isinstance(n, ast.FunctionDef) and n.name == "scene_hash"]
    assert defs == [f"scenefile.py:{defs[0].split(':')[1]}"], defs
    from lentis.batch import scene_hash as batch_hash
    from lentis.render import image_metadata, scene_hash as render_hash
    s = lt.Scene(width=8, height=6, objects=[lt.Sphere()])
    assert batch_hash is render_hash is lt.scenefile.scene_hash
    assert image_metadata(s, spp=1, seed=0, sampler="sobol")["scene_hash"] == batch_hash(s)
    assert len(batch_hash(s)) == 64 and batch_hash(s) != batch_hash(s.replace(width=9))


def test_the_lens_formulas_are_written_once():
    """tan(radians(fov) / 2) and atan(...) in python/lentis only in optics.py
    (and in the kernel translation, which hands the kernel tan(fov / 2))."""
    hits = []
    for p in PACKAGE.glob("*.py"):
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1):
            code = line.split("#")[0]
            if ("math.atan(" in code or "tan(math.radians" in code) and p.name not in ("optics.py", "kernel_scene.py"):
                hits.append(f"{p.name}:{i}")
    assert not hits, hits


def test_optics_values():
    assert optics.focal_length_mm(2 * math.degrees(math.atan(18 / 50))) == pytest.approx(50.0, rel=1e-12)
    assert optics.fov_of_focal_length(optics.focal_length_mm(40.0)) == pytest.approx(40.0, rel=1e-12)
    assert optics.aperture_of_f_number(50, 2.0) == pytest.approx(0.0125)
    assert optics.f_number_of_aperture(50, 0.0125) == pytest.approx(2.0) and optics.f_number_of_aperture(50, 0) == math.inf
    assert optics.film_distance(90.0, 640) == pytest.approx(320.0)
    cam = lt.Camera.physical(50, 2.0, focus_distance=3.0)
    assert cam.aperture == optics.aperture_of_f_number(50, 2.0) and cam.fov == optics.fov_of_focal_length(50)
    from lentis import cli, explore
    assert explore.dof_limits is optics.dof_limits and cli.focal_length_mm(cam.fov) == pytest.approx(50.0)


def test_precision_choices_and_kernel_precisions():
    from lentis import _native
    assert scene_module.PRECISION_CHOICES == ("auto", "float", "double")
    assert set(scene_module.PRECISION_CHOICES) == {"auto", *_native.PRECISIONS}
    assert not hasattr(scene_module, "PRECISIONS")


def test_version_lives_in_its_own_module():
    from lentis import _version
    assert lt.__version__ == _version.__version__
    assert f'__version__ = "{lt.__version__}"' in (PACKAGE / "_version.py").read_text()
    assert 'dynamic = ["version"]' in (REPO / "pyproject.toml").read_text()


def test_blades_are_checked_once_in_python():
    with pytest.raises(ValueError, match="camera.blades"):
        lt.Camera(blades=65)
    with pytest.raises(ValueError, match="camera.blades"):
        lt.Camera(blades=2)
    assert "blades" not in [ln for ln in (REPO / "cpp" / "bindings.cpp").read_text().splitlines() if "throw" in ln]


# --------------------------------------------------------------------------
# the shape registry
# --------------------------------------------------------------------------

def test_every_shape_is_registered_with_what_it_needs():
    assert list(scene_module.SHAPES) == ["sphere", "plane", "blob"]
    for name, cls in scene_module.SHAPES.items():
        assert cls.type_name == name and issubclass(cls, scene_module.Shape)
        assert getattr(lt, cls.__name__) is cls and cls.__name__ in lt.__all__
        for method in ("add_to", "extent", "describe", "centroid"):
            assert getattr(cls, method) is not getattr(scene_module.Shape, method), (name, method)


def test_a_new_shape_needs_only_its_dataclass(tmp_path):
    """A made-up shape, defined here, loads from a file, is described, joins the
    precision rule and reaches the kernel through its own call (here a sphere)."""

    @dataclasses.dataclass(frozen=True)
    class Ball(scene_module.Shape):
        type_name: ClassVar[str] = "test_ball"
        middle: tuple = (0.0, 0.0, 0.0)
        size: float = 1.0
        material: str = "default"
        name: Optional[str] = None

        def add_to(self, cs, **ids):
            cs.add_sphere(center=self.middle, radius=self.size, **ids)

        def extent(self):
            return max(abs(c) for c in self.middle) + self.size, self.size

        def describe(self):
            return f"a ball of size {self.size:g}"

        def centroid(self):
            return self.middle

    try:
        path = tmp_path / "ball.toml"
        path.write_text('width = 16\nheight = 12\n[camera]\nposition = [0, 0, -4]\n'
                        '[[objects]]\ntype = "test_ball"\nsize = 0.5\n')
        scene = lt.load_scene(path)
        assert isinstance(scene.objects[0], Ball) and scene.objects[0].size == 0.5
        assert lt.precision.scene_extent(scene)[1] == 0.5
        from lentis.cli import _describe_object
        assert "test_ball: a ball of size 0.5" in _describe_object(0, scene.objects[0], scene)
        depth = lt.render_aovs(scene, ("depth",))["depth"]
        same = lt.render_aovs(scene.replace(objects=[lt.Sphere(radius=0.5)]), ("depth",))["depth"]
        np.testing.assert_array_equal(depth, same)
        assert 3.5 < depth.min() < 3.55 and np.isinf(depth[0, 0])
        lt.save_scene(scene, tmp_path / "again.toml")
        assert 'type = "test_ball"' in (tmp_path / "again.toml").read_text()
    finally:
        del scene_module.SHAPES["test_ball"]


def test_a_shape_without_a_type_name_is_refused():
    with pytest.raises(TypeError, match="type_name"):
        class Nameless(scene_module.Shape):
            pass
    with pytest.raises(TypeError, match="type_name"):
        class Again(scene_module.Shape):
            type_name = "sphere"

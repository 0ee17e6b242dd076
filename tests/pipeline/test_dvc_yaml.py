"""dvc.yaml against the code: artifact paths, import-closure deps, and exactly the params a stage reads."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest

from tests.conftest import REPO
from uniexo import artifacts
from uniexo.config import Config
from uniexo.dev.deps import SOURCE_PREFIXES, dep_problems, import_closure, stages
from uniexo.dev.deps import covered as _covered
from uniexo.dev.deps import entry_point as _entry_point
from uniexo.pipeline.dvcfile import params_sections, paths

SRC = REPO / "src"
STAGES = stages(REPO)


def covered(path, deps):
    return _covered(path, deps, REPO)


def entry_point(stage):
    return _entry_point(stage, REPO)


def test_every_declared_output_and_input_is_an_artifacts_path():
    known = artifacts.declared_paths()
    for name, stage in STAGES.items():
        for key in ("outs", "metrics", "plots"):
            for p in paths(stage, key):
                assert p in known, f"{name}: {key} path {p} is not named in uniexo.artifacts"
        for p in paths(stage, "deps"):
            if p == "${data.source}":
                continue  # the user's clip folder (or synthetic/), checked below
            assert p.startswith(SOURCE_PREFIXES) or p in known, (
                f"{name}: dep {p} is neither source code nor an artifact"
            )


def test_the_data_source_folder_is_a_dependency():
    assert "${data.source}" in paths(STAGES["data"], "deps")
    assert (REPO / "synthetic").is_dir(), "data.source: synthetic needs its marker folder for DVC"


def test_closure_helper_sees_imports_inside_functions(tmp_path):
    entry = tmp_path / "entry.py"
    entry.write_text("def f():\n    from uniexo.motion import stitch\n")
    closure = import_closure(entry, SRC)
    assert SRC / "uniexo" / "motion" / "stitch.py" in closure
    assert SRC / "uniexo" / "motion" / "__init__.py" in closure and SRC / "uniexo" / "__init__.py" in closure


@pytest.mark.parametrize("name", sorted(STAGES))
def test_deps_are_exactly_the_code_the_stage_runs(name):
    """Missing: a change would not re-run the stage (stale outputs). Extra: a change re-runs it for nothing,
    e.g. editing one section's config module must not re-run stages that never load that section."""
    deps = paths(STAGES[name], "deps")
    assert entry_point(STAGES[name]).relative_to(REPO).as_posix() in deps, f"{name}: its entry point is not a dep"
    missing, needless = dep_problems(name, REPO, STAGES)
    fix = "uniexo dev deps --write"
    assert not missing, f"{name}: deps miss modules the stage runs: {missing} ({fix})"
    assert not needless, f"{name}: deps list code it never runs (an edit re-runs it for nothing): {needless} ({fix})"
    for d in deps:
        if d.startswith(SOURCE_PREFIXES):
            assert (REPO / d).exists(), f"{name}: dep {d} does not exist"


def test_a_section_module_is_a_dep_only_of_the_stages_that_load_it():
    evaluate_config = "src/uniexo/sections/evaluate.py"
    readers = {n for n in STAGES if "evaluate" in params_sections(n, REPO)}
    assert readers == {"evaluate"}
    for name, stage in STAGES.items():
        assert covered(REPO / evaluate_config, paths(stage, "deps")) == (name in readers), name


# -- params: what a body reads, statically ------------------------------------------------------


def _body_module(entry: Path) -> Path:
    for node in ast.walk(ast.parse(entry.read_text())):
        if (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.module.startswith("uniexo.pipeline.")
            and node.module != "uniexo.pipeline.common"
        ):
            return SRC.joinpath(*node.module.split(".")).with_suffix(".py")
    raise AssertionError(f"{entry} imports no stage body from uniexo.pipeline")


def _chain(node: ast.AST) -> list[str] | None:
    """`ctx.section.ik` -> ['ctx', 'section', 'ik']; None if not rooted at a name."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    return [node.id, *reversed(parts)] if isinstance(node, ast.Name) else None


def _section_fields(dotted: str) -> set[str]:
    obj = Config()  # the whole of params.yaml
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return {f"{dotted}.{f.name}" for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else {dotted}


def params_read(module: Path, name: str) -> set[str]:
    """Dotted params keys a body module reads through `ctx.section`, `ctx.cfg` or a local alias of them."""
    tree = ast.parse(module.read_text())
    roots = {"ctx": []}  # name -> dotted prefix it stands for ([] = the context itself)

    def key_of(chain: list[str]) -> str | None:
        if chain[0] not in roots:
            return None
        full = roots[chain[0]] + chain[1:]
        if full[:1] == ["section"]:
            return ".".join([name, *full[1:]])
        if full[:1] == ["cfg"] and len(full) > 1:
            return ".".join(full[1:])
        return None

    for node in ast.walk(tree):  # aliases: `d = ctx.section`, `s = ctx.cfg.stitch`
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            chain = _chain(node.value)
            if chain and chain[0] == "ctx" and chain[1:2] in (["section"], ["cfg"]):
                roots[node.targets[0].id] = chain[1:]
    inner = {id(n.value) for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    read: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Attribute, ast.Name)) and id(node) not in inner:
            chain = _chain(node)
            if chain and chain != ["ctx"] and not (isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store)):
                key = key_of(chain)
                if key:
                    read |= _section_fields(key)  # a whole (sub)section passed on counts as reading all of it
    return read


def output_neutral_params(module: Path) -> set[str]:
    """The body module's `OUTPUT_NEUTRAL_PARAMS`: keys it reads only for speed (e.g. worker counts)."""
    for node in ast.parse(module.read_text()).body:
        if isinstance(node, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "OUTPUT_NEUTRAL_PARAMS" for t in node.targets
        ):
            return set(ast.literal_eval(node.value))
    return set()


def _covers(declared: str, key: str) -> bool:
    return key == declared or key.startswith(declared + ".")


@pytest.mark.parametrize("name", sorted(STAGES))
def test_params_are_exactly_the_keys_the_stage_reads(name):
    stage = STAGES[name]
    declared = [p if isinstance(p, str) else next(iter(p)) for p in stage.get("params", [])]
    assert "profile" in declared, f"{name}: every value may depend on the profile"
    body = _body_module(entry_point(stage))
    neutral = output_neutral_params(body)
    read = params_read(body, name.split("@")[0])
    assert not neutral & set(declared), (
        f"{name}: lists params it declares output-neutral: {sorted(neutral & set(declared))}"
    )
    read -= neutral
    assert read, f"{name}: its body reads no params through ctx (convention broken?)"
    unwatched = sorted(k for k in read if not any(_covers(d, k) for d in declared))
    assert not unwatched, f"{name}: reads params dvc.yaml does not list (stale outputs on change): {unwatched}"
    unread = sorted(d for d in declared if d != "profile" and not any(_covers(d, k) or _covers(k, d) for k in read))
    assert not unread, f"{name}: dvc.yaml lists params the stage never reads (needless re-runs): {unread}"


def test_params_reader_sees_aliases_and_ignores_speed_only_keys():
    """The reader itself: `retarget.workers` is read, but only for speed, so dvc.yaml must not list it."""
    body = SRC / "uniexo" / "pipeline" / "retarget.py"
    read = params_read(body, "retarget")
    assert "retarget.workers" in read and "retarget.on_bad_clip" in read
    assert output_neutral_params(body) == {"retarget.workers"}
    assert "retarget.workers" not in STAGES["retarget"]["params"]
    assert any(k.startswith("retarget.ik.") for k in read)
    assert "data.source" in params_read(SRC / "uniexo" / "pipeline" / "data.py", "data")  # via `d = ctx.section`

"""The coadapt stage's builder takes what the stage gives it and nothing else: an option no caller passes is a
second way to set a params value (`coadapt.num_envs`, `coadapt.critic_warmup_iterations`) that nothing runs."""

from __future__ import annotations

import ast

from tests.conftest import REPO

MODULE = REPO / "src" / "uniexo" / "pipeline" / "coadapt.py"


def test_every_parameter_of_build_coadapt_is_passed_by_the_stage():
    tree = ast.parse(MODULE.read_text())
    funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    builder = funcs["build_coadapt"].args
    params = [a.arg for a in builder.posonlyargs + builder.args + builder.kwonlyargs]
    calls = [
        n
        for n in ast.walk(funcs["run_coadapt"])
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "build_coadapt"
    ]
    assert len(calls) == 1
    passed = params[: len(calls[0].args)] + [k.arg for k in calls[0].keywords]
    assert sorted(passed) == sorted(params), f"parameters no caller passes: {sorted(set(params) - set(passed))}"

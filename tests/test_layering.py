"""The layers run one way: the model imports no adapter, ``policies`` never imports back, and
importing the packages loads no plotting or optional library until it is used."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODEL = ("codes", "validate", "rewards", "config", "table", "actions", "robot", "belief", "tracker",
         "coordinator", "observation", "files", "batch_tables", "batch")
ADAPTERS = ("spaces", "agents", "aec_env", "parallel_env", "gym_env", "render", "registration", "vector")
OPTIONAL = ("matplotlib", "PIL", "pygame", "tqdm", "torch", "ray", "pomdp_py", "sb3_contrib", "stable_baselines3")


def imported(path: Path) -> set[str]:
    """Every module a file imports, relative ones as their bare name (``.table`` -> ``table``)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            names.add(node.module.split(".")[0] if node.module else "")
    return names


@pytest.mark.parametrize("module", MODEL)
def test_the_model_layer_imports_no_adapter_and_no_env_library(module):
    names = imported(ROOT / "restaurant_marl" / f"{module}.py")
    assert not names & set(ADAPTERS), names
    assert not names & {"gymnasium", "pettingzoo", "policies"}, names


def test_restaurant_marl_never_imports_policies():
    for path in (ROOT / "restaurant_marl").glob("*.py"):
        assert "policies" not in imported(path), path


def test_importing_the_packages_loads_no_optional_library():
    code = ("import sys, restaurant_marl, policies; print(sorted({m.split('.')[0] for m in sys.modules} & "
            f"set({OPTIONAL!r})), sorted(m for m in sys.modules if m.startswith('policies.lab')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert out.returncode == 0 and out.stdout.split() == ["[]", "[]"], (out.stdout, out.stderr)

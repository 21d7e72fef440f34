"""The layer contract in pyproject.toml names every module of the product, so none escapes lint-imports."""

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_companion_module_sits_in_a_layer():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
    layers = next(c for c in config["contracts"] if c["type"] == "layers")["layers"]
    named = {m for layer in layers for m in re.split(r"\s*[|:]\s*", layer)}
    package = ROOT / "companion"
    modules = {f"companion.{p.stem}" for p in package.glob("*.py") if p.stem != "__init__"}
    modules |= {f"companion.{p.name}" for p in package.iterdir() if (p / "__init__.py").exists()}
    assert modules - named == set(), "modules in no layer"
    assert named - modules - {"geo"} == set(), "layers naming no module"

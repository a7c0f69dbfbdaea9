"""Configuration: YAML files -> frozen pydantic models, with errors that name the field.

Every model forbids unknown keys, so a misspelt field fails instead of being ignored.
"""
from __future__ import annotations

import functools
import os
import sys
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from .errors import ConfigError

M = TypeVar("M", bound=BaseModel)


class Params(BaseModel):
    """Base of all user-facing parameter models: frozen, strict about unknown keys."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    def model_copy(self, *, update: dict[str, Any] | None = None, deep: bool = False):
        """Pydantic's copy, less what ``functools.cached_property`` cached on this model when
        ``update`` changes fields: the cache lives in the instance ``__dict__``, which the copy
        takes over, so a copy with another gear ratio kept the original's motor constants."""
        copy = super().model_copy(update=update, deep=deep)
        if update:
            for name in _cached_properties(type(self)):
                copy.__dict__.pop(name, None)
        return copy


@functools.cache
def _cached_properties(cls: type) -> tuple[str, ...]:
    return tuple(name for klass in cls.__mro__ for name, v in vars(klass).items()
                 if isinstance(v, functools.cached_property))


def _describe(err: ValidationError, root: str) -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in (root, *e["loc"]) if p != "")
        got = e.get("input")
        got_s = "" if isinstance(got, dict) else f" (got {got!r})"
        lines.append(f"{loc}: {e['msg']}{got_s}")
    return "; ".join(lines)


def validate(model: type[M], data: Any, root: str = "") -> M:
    """``model.model_validate(data)`` raising ConfigError with dotted field names."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(_describe(err, root)) from None


def config_dir() -> Path:
    """Folder of the package's YAML files.

    Looked up in order: $SCREW_VEHICLE_SIM_CONFIG, the source checkout (``config/`` beside the
    package), the installed share folder (pip: <prefix>/share/screw_vehicle_sim/config; colcon:
    the ament share directory).
    """
    env = os.environ.get("SCREW_VEHICLE_SIM_CONFIG")
    candidates = [Path(env)] if env else []
    candidates.append(Path(__file__).resolve().parent.parent / "config")
    candidates.append(Path(sys.prefix) / "share" / "screw_vehicle_sim" / "config")
    try:  # on a ROS 2 machine after colcon build
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("screw_vehicle_sim")) / "config")
    except Exception:  # noqa: BLE001 - ament index absent or package not in it
        pass
    for c in candidates:
        if (c / "materials.yaml").is_file():
            return c
    raise ConfigError("cannot find the config folder (materials.yaml); set SCREW_VEHICLE_SIM_CONFIG")


def load_yaml(path: str | os.PathLike) -> dict:
    """Read a YAML mapping; a bare name is looked up in ``config_dir()``."""
    p = Path(path)
    if not p.suffix:
        p = p.with_suffix(".yaml")
    if not p.is_file() and not p.is_absolute():
        p = config_dir() / p
    if not p.is_file():
        raise ConfigError(f"config file not found: {path}")
    with open(p) as fh:
        data = yaml.safe_load(fh)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: top level must be a mapping, got {type(data).__name__}")
    return data


def load(model: type[M], path: str | os.PathLike, overrides: dict | None = None) -> M:
    """Load and validate ``path`` into ``model``, with optional nested ``overrides``."""
    data = load_yaml(path)
    if overrides:
        data = deep_merge(data, overrides)
    return validate(model, data, root=Path(path).stem)


def deep_merge(base: dict, over: dict) -> dict:
    """Recursive dict merge (``over`` wins)."""
    out = dict(base)
    for k, v in over.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out

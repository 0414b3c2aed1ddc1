"""Every setting rvlab.toml accepts, as the Settings screen edits it, derived from `rvlab.config`'s dataclasses
so a new setting appears on the screen without being copied here. Plain Python (no textual).

A field's allowed values come from `rvlab.choices` (`SETTING_CHOICES`, which `config.validate` checks against
too), so the screen offers exactly what validation accepts.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, get_args, get_origin, get_type_hints

from rvlab.choices import SETTING_CHOICES
from rvlab.config import ROLES, Settings

SECRET_KEYS = ("api_key",)  # fields whose value is shown masked


@dataclass(frozen=True)
class SettingField:
    key: str  # dotted, as in rvlab.toml and RVLAB_* variables: llm.roles.planner.model
    type: Any  # the declared type: bool, int, float, str, list[str], int | None
    choices: tuple[str, ...] = ()

    @property
    def section(self) -> str:
        return self.key.rpartition(".")[0] or "general"

    @property
    def name(self) -> str:
        return self.key.rpartition(".")[2]

    @property
    def secret(self) -> bool:
        return any(self.name.endswith(s) for s in SECRET_KEYS)

    @property
    def optional(self) -> bool:
        return type(None) in get_args(self.type)

    @property
    def base(self) -> Any:
        args = [a for a in get_args(self.type) if a is not type(None)]
        return args[0] if self.optional and args else self.type

    @property
    def is_list(self) -> bool:
        return get_origin(self.base) is list


def _walk(obj: Any, prefix: str) -> list[tuple[str, Any]]:
    out: list[tuple[str, Any]] = []
    for name, typ in get_type_hints(type(obj)).items():
        if name.startswith("_") or name not in {f.name for f in dataclasses.fields(obj)}:
            continue
        value = getattr(obj, name)
        key = f"{prefix}{name}"
        if dataclasses.is_dataclass(value):
            out += _walk(value, key + ".")
        elif isinstance(value, dict) and name == "roles":
            for role in ROLES:
                out += _walk(value[role], f"{key}.{role}.")
        else:
            out.append((key, typ))
    return out


def choices_for(key: str) -> tuple[str, ...]:
    """The values a setting may take (`rvlab.choices`); () for a free value."""
    return SETTING_CHOICES.get(key, ())


@lru_cache(maxsize=1)
def setting_fields() -> tuple[SettingField, ...]:
    """Every settable key, in the dataclasses' order (sections as rvlab.toml's tables)."""
    return tuple(SettingField(key, typ, choices_for(key)) for key, typ in _walk(Settings(), ""))


def get_value(settings: Settings, key: str) -> Any:
    obj: Any = settings
    for part in key.split("."):
        obj = obj[part] if isinstance(obj, dict) else getattr(obj, part)
    return obj


def set_value(settings: Settings, key: str, value: Any) -> None:
    """Set without coercion (the screen's values go through `config.set_dotted`, which coerces and checks)."""
    *path, last = key.split(".")
    obj: Any = settings
    for part in path:
        obj = obj[part] if isinstance(obj, dict) else getattr(obj, part)
    setattr(obj, last, value)


def as_text(field: SettingField, value: Any) -> str:
    """A value as the person types it: lists as a JSON array, no value as an empty field."""
    if value is None:
        return ""
    if field.is_list:
        return json.dumps(list(value))
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def changed_keys(before: Settings, after: Settings) -> dict[str, Any]:
    """The keys whose value differs, with the new value."""
    return {f.key: get_value(after, f.key) for f in setting_fields()
            if get_value(before, f.key) != get_value(after, f.key)}


def copy_settings(settings: Settings) -> Settings:
    return copy.deepcopy(settings)

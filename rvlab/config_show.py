"""`rvlab config`: which file is read, what each settings layer (defaults < file < environment < flags) sets,
and the effective value of every setting with the layer it came from. It answers "why does my run use X?"
without reading code; secrets are masked as in a run directory's settings.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
from typing import Any, Mapping, TextIO

from rvlab.config import Settings, config_file, env_items, read_config_file

SECRETS = ("llm.openai_api_key", "library.qdrant_api_key")


def flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested tables -> dotted keys (`llm.roles.planner.model`)."""
    flat: dict[str, Any] = {}
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat |= flatten(value, dotted + ".")
        else:
            flat[dotted] = value
    return flat


def _mask(key: str, value: Any) -> Any:
    return "***" if key in SECRETS and value else value


def explain(settings: Settings, overrides: Mapping[str, Any], flag_names: Mapping[str, str],
            environ: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The layers and the effective settings as one JSON-ready document. `settings` are the loaded ones (the
    CLI has already validated every layer); `overrides` the dotted keys set by flags, `flag_names` their flags."""
    environ = os.environ if environ is None else environ
    file = config_file(environ)
    explicit = bool(environ.get("RVLAB_CONFIG"))
    file_values = flatten(read_config_file(file, explicit=explicit))
    layers = [
        {"layer": "defaults", "source": "rvlab.config", "values": {}},
        {"layer": "file", "source": str(file), "exists": file.is_file(),
         "values": {k: _mask(k, v) for k, v in file_values.items()}},
        {"layer": "environment", "source": "RVLAB_* and OLLAMA_HOST, QDRANT_API_KEY, OPENAI_API_KEY",
         "values": {dotted: {"variable": name, "value": _mask(dotted, value)}
                    for name, dotted, value in env_items(environ)}},
        {"layer": "flags", "source": "this command line",
         "values": {k: {"flag": flag_names.get(k, k), "value": _mask(k, v)}
                    for k, v in overrides.items() if v is not None}},
    ]
    defaults = flatten(dataclasses.asdict(Settings()))
    effective = flatten(settings.to_dict())
    rows = {}
    for key, value in effective.items():
        origin = "default"
        for layer in layers[1:]:
            if key in layer["values"]:
                origin = layer["layer"]
        rows[key] = {"value": value, "from": origin, "default": _mask(key, defaults.get(key))}
    return {"config_file": str(file), "config_file_exists": file.is_file(),
            "config_file_from": "RVLAB_CONFIG" if explicit else "the user config dir",
            "home": str(settings.home_dir), "library": str(settings.library_dir),
            "layers": layers, "settings": rows}


def _fmt(value: Any) -> str:
    return json.dumps(value) if not isinstance(value, (int, float)) or isinstance(value, bool) else str(value)


def format_text(doc: dict[str, Any]) -> str:
    if doc["config_file"] == os.devnull:
        head = f"config file: none (RVLAB_CONFIG={os.devnull})"
    else:
        state = "" if doc["config_file_exists"] else " (not found: the defaults apply)"
        head = f"config file: {doc['config_file']}{state} (from {doc['config_file_from']})"
    lines = [head,
             f"home: {doc['home']}", f"library: {doc['library']}", "",
             "layers (a later one wins): defaults < file < environment < flags"]
    for layer in doc["layers"][1:]:
        values = layer["values"]
        lines.append(f"  {layer['layer']}: " + ("nothing set" if not values else f"{len(values)} setting(s)"))
        for key, value in values.items():
            if isinstance(value, dict) and "variable" in value:
                lines.append(f"    {key} = {_fmt(value['value'])}  ({value['variable']})")
            elif isinstance(value, dict) and "flag" in value:
                lines.append(f"    {key} = {_fmt(value['value'])}  ({value['flag']})")
            else:
                lines.append(f"    {key} = {_fmt(value)}")
    lines += ["", "effective settings:"]
    width = max(len(k) for k in doc["settings"])
    for key, row in doc["settings"].items():
        origin = "" if row["from"] == "default" else f"  [{row['from']}; default {_fmt(row['default'])}]"
        lines.append(f"  {key.ljust(width)} = {_fmt(row['value'])}{origin}")
    return "\n".join(lines)


def cmd_config(args: argparse.Namespace, settings: Settings, out: TextIO | None = None) -> int:
    from rvlab.usage import FLAG_SETTINGS, settings_overrides

    out = out or sys.stdout
    doc = explain(settings, settings_overrides(args), {key: flag for flag, _, key in FLAG_SETTINGS})
    print(json.dumps(doc, default=str) if args.json else format_text(doc), file=out)
    return 0

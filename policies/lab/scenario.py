"""Scenario files: TOML holding ``RestaurantConfig`` fields, read into a validated config.

The fields sit either at the top level or in one ``[restaurant]`` table, never both: a file
with both would have one half silently ignored, so it is refused. Every problem (unreadable,
not UTF-8, not TOML, an unknown field, a value the config refuses) is a :class:`ScenarioError`
naming the file.
"""

from __future__ import annotations

from typing import Any

from restaurant_marl import RestaurantConfig

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

__all__ = ["ScenarioError", "load_config", "read_toml"]


class ScenarioError(ValueError):
    """A scenario file (or ``--tables``) that does not give a valid config."""


def load_config(path: str | None, tables: int | None) -> RestaurantConfig:
    """The scenario file's config (the default config without one), ``--tables`` on top."""
    values = _config_values(path, read_toml(path)) if path is not None else {}
    if tables is not None:
        values["n_tables"] = tables
    try:
        return RestaurantConfig.from_mapping(values)
    except (ValueError, TypeError, OverflowError) as err:
        raise ScenarioError(f"scenario {path or '(command line)'}: {err}") from None


def read_toml(path: str) -> dict[str, Any]:
    try:
        with open(path, "rb") as f:
            data = f.read()
        return tomllib.loads(data.removeprefix(b"\xef\xbb\xbf").decode("utf-8"))  # a BOM is no TOML error
    except OSError as err:
        raise ScenarioError(f"cannot read scenario {path}: {err.strerror or err}") from None
    except RecursionError:
        raise ScenarioError(f"scenario {path} nests its tables too deeply to read") from None
    except UnicodeDecodeError as err:
        raise ScenarioError(f"scenario {path} is not UTF-8 text (byte {err.start}): TOML files are UTF-8") from None
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"scenario {path} is not valid TOML: {err}") from None


def _config_values(path: str, document: dict[str, Any]) -> dict[str, Any]:
    """The config fields: the ``[restaurant]`` table if there is one, else the top level."""
    if "restaurant" not in document:
        return document
    table = document["restaurant"]
    if not isinstance(table, dict):
        raise ScenarioError(f"scenario {path}: 'restaurant' must be a table ([restaurant]) of "
                            f"RestaurantConfig fields, not {type(table).__name__}")
    others = sorted(k for k in document if k != "restaurant")
    if others:
        raise ScenarioError(f"scenario {path}: keys {others} sit beside the [restaurant] table and would be "
                            f"ignored; put every field inside [restaurant] or drop the table header")
    return dict(table)

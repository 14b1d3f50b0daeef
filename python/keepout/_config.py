"""Configs from TOML files and keyword overrides, through the command line's
own config builder: the same keys, the same checks, the same messages."""

import math
import os

from . import _keepout


def shown(v):
    """a value as an error message quotes it: its repr, cut to 60 characters"""
    r = repr(v)
    return r if len(r) <= 60 else r[:57] + "..."


def check_integer(value, name, lo, hi):
    """value as an int, if it is an integer (an int or a numpy integer; not a
    bool, not a float, not a string) in [lo, hi]; else TypeError or ValueError
    naming the argument, the value and the range"""
    import operator

    if isinstance(value, bool) or type(value).__name__ == "bool_":
        raise TypeError(f"{name}: {value!r} is a bool; expected an integer in [{lo}, {hi}]")
    try:
        v = operator.index(value)
    except TypeError:
        raise TypeError(f"{name}: {shown(value)} is a {type(value).__name__}; expected an integer in [{lo}, {hi}]") \
            from None
    if not lo <= v <= hi:
        raise ValueError(f"{name}: {v} is out of range; expected an integer in [{lo}, {hi}]")
    return v


SEED_MAX = 2 ** 64 - 1


def toml_string(s):
    """a TOML basic string holding exactly s (any character, control characters escaped)"""
    out = ['"']
    for c in s:
        if c == '"' or c == "\\":
            out.append("\\" + c)
        elif ord(c) < 0x20 or ord(c) == 0x7F:
            out.append(f"\\u{ord(c):04X}")
        else:
            out.append(c)
    out.append('"')
    return "".join(out)


def toml_value(key, value):
    """a Python value as the TOML text `--set key=value` takes"""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        try:
            value.encode("utf-8")
        except UnicodeEncodeError as e:
            raise _keepout.ConfigError(f"{key}: not text: {e.reason} at character {e.start}") from None
        return toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(key, v) for v in value) + "]"
    try:  # numpy scalars
        import numpy as np

        if isinstance(value, np.bool_):
            return toml_value(key, bool(value))
        if isinstance(value, np.integer):
            return toml_value(key, int(value))
        if isinstance(value, np.floating):
            return toml_value(key, float(value))
    except ImportError:  # pragma: no cover
        pass
    raise _keepout.ConfigError(f"{key}: a value of type {type(value).__name__}; expected a bool, number, string or list")


def override_strings(overrides):
    """{"rules.time_limit_s": 20} or rules__time_limit_s=20 as ["rules.time_limit_s=20"]"""
    out = []
    for key, value in overrides.items():
        dotted = key.replace("__", ".")
        out.append(f"{dotted}={toml_value(dotted, value)}")
    return out


def load_config(config=None, **overrides):
    """A validated Config: the defaults, then `config` (a TOML file's path),
    then the overrides. A Config already built is returned as it is, and
    takes no overrides.
    Keys are the dotted keys of `keepout config --dump`; in a keyword, write
    `__` for each dot (rules__time_limit_s=20), or pass a dict with **.
    Raises keepout.ConfigError (a ValueError) naming the file:line:col or the
    override, the key and what is allowed."""
    if isinstance(config, _keepout.Config):
        if overrides:
            raise _keepout.ConfigError("overrides cannot be applied to a built Config; pass its TOML file instead")
        return config
    if config is not None:
        config = os.fspath(config)
    return _keepout.load_config(config, override_strings(overrides))

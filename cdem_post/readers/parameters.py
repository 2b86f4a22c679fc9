"""``model_parameters.txt`` (the Summary) and other ``key = value`` files.

Format, line by line: ``key = value`` or ``key: value``; ``#`` starts a comment (whole line or
after a value); blank lines are ignored; lines of any other shape (titles, rulers) are skipped,
since cdem2D's own summary layout is not public. Keys are compared in lower case with spaces and
dashes turned into underscores. Values become ``int``, ``float``, ``bool`` (true/false, yes/no,
on/off), a list of numbers (comma or space separated), ``None`` (``none``/``null``) or stay text.
Units are those of the writer; ours are SI and named in the key (``dt_s``, ``kn_n_per_m``).
"""

from __future__ import annotations

import os
import re

_LINE = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_ \-\.()/]*?)\s*[=:]\s*(.*?)\s*$")
_BOOL = {"true": True, "yes": True, "on": True, "false": False, "no": False, "off": False}


def normalize_key(key: str) -> str:
    return re.sub(r"[\s\-]+", "_", key.strip().lower())


def parse_value(text: str):
    """Turn a value's text into int, float, bool, None, a list of numbers, or keep it."""
    t = text.strip()
    low = t.lower()
    if low in _BOOL:
        return _BOOL[low]
    if low in ("none", "null", ""):
        return None
    for conv in (int, float):
        try:
            return conv(t.replace("D", "e").replace("d", "e") if conv is float else t)
        except ValueError:
            pass
    parts = [p for p in re.split(r"[,\s]+", t.strip("[]() ")) if p]
    if len(parts) > 1:
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            return t
        return [int(n) if n.is_integer() and "." not in p and "e" not in p.lower() else n
                for n, p in zip(nums, parts)]
    return t


def read_key_values(path: str | os.PathLike) -> dict:
    """Read every ``key = value`` / ``key: value`` line of a text file into a dict."""
    out: dict = {}
    with open(path, encoding="utf-8", errors="replace") as fh:
        for raw in fh:
            line = raw.split("#", 1)[0].rstrip("\r\n")
            m = _LINE.match(line)
            if not m or not m.group(2):
                continue
            out[normalize_key(m.group(1))] = parse_value(m.group(2))
    return out

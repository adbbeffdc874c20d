"""Line numbers of the keys of a TOML text (tomllib keeps none), for errors that name the line.

Shared by the readers of the project's TOML files (verify/spec.py's requirements files,
cosim/scenarios.py's scenario files) so each mistake is reported as ``file:line: key: problem``.
"""

from __future__ import annotations

import tomllib

__all__ = ["TomlLines"]


class TomlLines:
    """Line numbers of keys in the TOML text (tomllib keeps none)."""

    def __init__(self, text: str) -> None:
        self.lines: dict[tuple[str, ...], int] = {}
        table: tuple[str, ...] = ()
        for no, raw in enumerate(text.splitlines(), start=1):
            line = raw.strip()
            if not line or line.startswith("#"):
                continue
            if line.startswith("["):
                head = line.split("]]" if line.startswith("[[") else "]")[0].lstrip("[") if "]" in line else ""
                table = self._key_path(head) or table
                self.lines.setdefault(table, no)
            elif "=" in line:
                path = self._key_path(line.split("=", 1)[0])
                if path:
                    self.lines.setdefault(table + path, no)

    @staticmethod
    def _key_path(key: str) -> tuple[str, ...]:
        try:
            d = tomllib.loads(f"{key.strip()} = 0")
        except tomllib.TOMLDecodeError:
            return ()
        out = []
        while isinstance(d, dict) and len(d) == 1:
            k, d = next(iter(d.items()))
            out.append(k)
        return tuple(out)

    def line(self, *path: str) -> int | None:
        """The line of ``path`` (a key's table path), else of its nearest enclosing table."""
        for n in range(len(path), 0, -1):
            if path[:n] in self.lines:
                return self.lines[path[:n]]
        return None

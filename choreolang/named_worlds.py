"""The worlds `--world` knows by name, as their TOML text (docs/world-format.md).

Apart from `choreolang.world`, which reads them, so that `choreo check`'s options can name
them without importing the world reader.
"""

from __future__ import annotations

THESIS_ROOM_TOML = """\
# The thesis's simulated room (§7.1): a square of 10.673 m, walls 2 m high, no obstacles.
# The formation starts near the left wall, heading +x, with room for Listings 7.1 and 7.2.
version = 1
name = "thesis-room"

[room]
outline = [[0.0, 0.0], [10.673, 0.0], [10.673, 10.673], [0.0, 10.673]]
wall_height_m = 2.0

[start]
x_m = 2.0
y_m = 6.5
heading_deg = 0.0
"""

NAMED_WORLDS: dict[str, str] = {"thesis-room": THESIS_ROOM_TOML}
"""Worlds available by name (`--world thesis-room`), as their TOML text."""

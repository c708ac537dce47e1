"""choreo: a language and toolchain for choreographies of mobile robots driving in formation."""

__version__ = "0.1.0"

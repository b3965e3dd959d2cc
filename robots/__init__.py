"""Per-robot limit files (TOML), installed as ``jointtime.robot_data``; read by ``jointtime.robots``."""

"""Built-in scenario files (package data), listed by ``uavform scenarios``."""

"""The paper's controllers as pure, deterministic blocks (no I/O, no master)."""

"""Flat state dicts: a part's state (numpy arrays by name) nested under a prefix, and back. What a
checkpoint stores (sim.world.checkpoint) is one such dict of every part of a World."""


def nested(prefix: str, state: dict) -> dict:
    """The keys of a part's state under `prefix.`."""
    return {f"{prefix}.{key}": value for key, value in state.items()}


def subset(state: dict, prefix: str) -> dict:
    """The part of a flat state under `prefix.` (nested's inverse)."""
    head = prefix + "."
    return {key[len(head):]: value for key, value in state.items() if key.startswith(head)}

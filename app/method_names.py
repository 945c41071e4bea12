"""Deprecated: the method names now come from the registry, `tpfc.app.methods.METHODS`; this
re-export stays only until `app/cli.py` imports them from there."""

from tpfc.app.methods import METHODS

__all__ = ["METHODS"]

"""Gymnasium environments of the scenarios' worlds."""

"""T-PFC Sim: the `tpfc` package (this folder installs as `tpfc`; see pyproject.toml)."""

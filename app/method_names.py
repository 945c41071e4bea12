"""The method names of the command line, in a module light enough for argument parsing (the
companion prints its port before it imports any solver)."""

METHODS = ("tpfc", "tpfc-active", "tlqr", "ilqg", "nmpc", "nmpc-primal")

"""Process plumbing every face shares: signal handling, numbered session files, strict JSON."""

"""The application's domain: scenario files, the method and vehicle-kind registries, option ranges
and the initial guess."""

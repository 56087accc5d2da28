"""The YAML problem spec: schema, loading with field-path errors, cross-field checks, and building the Scenario."""

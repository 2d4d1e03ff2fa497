"""The parameter store (schema, values file, persistence) and its generated documentation."""

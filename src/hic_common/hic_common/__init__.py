"""hic_common: robot models, errors, parameter schemas, message helpers, the node runner (no other hic package)."""

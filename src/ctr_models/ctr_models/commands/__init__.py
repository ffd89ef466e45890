"""Sub-commands of the ``ctr-models`` CLI, one module each."""

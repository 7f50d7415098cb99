"""fetchd command-line entry points: ``fetchd`` (the daemon) and ``fetchctl`` (its client)."""

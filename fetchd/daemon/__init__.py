"""fetchd daemon: process lifecycle, JSON-RPC socket server, systemd integration."""

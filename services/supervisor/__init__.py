"""services.supervisor: the controller manager (spawn, switch transactions, fallbacks)."""

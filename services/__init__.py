"""Process entry points of the stack, one package per service."""

"""A controller host for any group of any robot file (``python -m services.ctrl --robot GROUP``)."""

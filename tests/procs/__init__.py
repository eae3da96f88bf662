"""Child processes started by the tests."""

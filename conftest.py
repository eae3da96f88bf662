"""Repository-root conftest: makes the checkout importable when the package is not installed."""

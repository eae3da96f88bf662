"""Repository-root conftest: makes the checkout importable when the package is not installed."""

import os
import tempfile

# `mobman up` keeps its stacks' state files in $MOBMAN_STATE_DIR: the tests get a folder of their
# own, so they never see (or `mobman down`) a stack a developer runs on this machine.
os.environ["MOBMAN_STATE_DIR"] = tempfile.mkdtemp(prefix="mobman-test-state-")

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

# Caches (compiled programs, simulations) of the test run go to a folder of its own,
# never the user's ~/.cache/rigc; subprocesses inherit it.
import os  # noqa: E402
import tempfile  # noqa: E402

os.environ.setdefault("RIGC_CACHE_DIR", tempfile.mkdtemp(prefix="rigc-test-cache-"))

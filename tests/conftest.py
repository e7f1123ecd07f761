import sys
from pathlib import Path

# the helper modules of the tests (collisions.py, reference.py) are imported by name
sys.path.insert(0, str(Path(__file__).parent))

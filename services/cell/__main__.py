"""``python -m services.cell``: the orchestrator; runs a session per ``binpick/cell/run`` request."""

import sys

from common.service_main import run_service
from services.cell.config import CellConfig
from services.cell.service import register

if __name__ == "__main__":
    sys.exit(run_service("cell", register, CellConfig))

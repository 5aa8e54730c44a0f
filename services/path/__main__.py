"""``python -m services.path [--router EP] [--namespace NS] [--config FILE.json]``: the path planning service."""

import sys

from common.service_main import run_service
from services.path.config import PathConfig
from services.path.service import register

if __name__ == "__main__":
    sys.exit(run_service("path", register, PathConfig))
